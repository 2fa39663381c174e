#!/usr/bin/env bash
# Runs CMD in a fresh network namespace where only loopback is up, so DDS traffic can neither
# leave the machine nor meet another test's. Also a fresh PID namespace: when CMD's shell ends
# (or this script is killed), the kernel kills every process CMD left behind.
#
#   tools/netns-run.sh CMD [ARGS...]
#
# Sets ROS_DOMAIN_ID to a random domain (1..200) unless it is set, and SWAN_DDS_INTERFACES=lo
# unless it is set. Needs root (or CAP_SYS_ADMIN), util-linux's unshare and iproute2's ip.
set -euo pipefail
if [ $# -eq 0 ]; then
    echo "usage: tools/netns-run.sh CMD [ARGS...]" >&2
    exit 64
fi
for tool in unshare:util-linux ip:iproute2; do
    if ! command -v "${tool%%:*}" >/dev/null; then
        echo "netns-run: \`${tool%%:*}\` not found: apt-get install ${tool#*:}" >&2
        exit 127
    fi
done
if ! unshare --net --pid --fork true 2>/dev/null; then
    echo "netns-run: cannot create network namespaces here (unshare --net --pid): run as root" >&2
    exit 125
fi
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( RANDOM % 200 + 1 ))}"
export SWAN_DDS_INTERFACES="${SWAN_DDS_INTERFACES:-lo}"
# bash stays PID 1 of the namespace (CMD is not exec'd), so CMD gets ordinary signal handling.
exec unshare --net --pid --fork --kill-child -- bash -c 'ip link set lo up || exit 125; "$@"' netns-run "$@"
