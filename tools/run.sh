#!/usr/bin/env bash
# The main job (README): builds Swan and runs it against the headless simulator.
#
#   tools/run.sh [SCENE] [EPISODES] [REAL_TIME_FACTOR]
#
# SCENE is a built-in scene (training, test1_obstacles, test2_crowd, test3_indoor) or a scene
# file; defaults: training, 1 episode, 10x real time. The simulator publishes on the DDS domain
# in ROS_DOMAIN_ID (default 0), so `ros2 topic echo /scan_front` in another terminal sees it;
# the episode events are printed here. Ctrl-C stops everything.
#
# The navigation nodes (leg tracker, maps, planner, tracker) are not wired into this command
# yet: until they are, nothing drives /cmd_vel, the robot stands at its start and the crowd
# walks around it, so each episode ends at its time limit.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
scene="${1:-training}"
episodes="${2:-1}"
rtf="${3:-10.0}"
cargo build --release --locked -p swan-ros --bin headless_sim --bin swan_echo
bin="${CARGO_TARGET_DIR:-target}/release"

pids=()
cleanup() { kill "${pids[@]}" 2>/dev/null || true; wait 2>/dev/null || true; }
trap cleanup EXIT INT TERM

"$bin/swan_echo" /sim/events swan_msgs/msg/EpisodeEvent --qos latched --count $((3 * episodes)) \
    --timeout-s 3600 &
pids+=($!)
"$bin/headless_sim" --ros-args -p "sim.scene_file:=$scene" -p "episodes:=$episodes" \
    -p "real_time_factor:=$rtf" -p sim.episode.time_limit_s:=20.0
