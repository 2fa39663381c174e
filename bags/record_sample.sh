#!/usr/bin/env bash
# Records one sample bag from headless_sim, driving it with a constant /cmd_vel played from a
# looping 1 s bag (bags/make_cmd_vel.py). Run from the repository root, inside a fresh network
# namespace:
#
#   [RTF=1.0] tools/netns-run.sh bags/record_sample.sh OUT_DIR SCENE SEED SECONDS SPEED YAW_RATE
#
# RTF: the simulator's real_time_factor (and the /cmd_vel player's rate); 1 for the samples.
#
# Needs target/.../swan-bag and headless_sim built (cargo build -p swan --bin swan-bag
# --bin headless_sim) and the test python (export SWAN_PYTHON=$(tools/python-env.sh)).
set -euo pipefail
out=$1 scene=$2 seed=$3 secs=$4 speed=$5 yaw=$6
bin_dir=${SWAN_BIN_DIR:-target/debug}
py=${SWAN_PYTHON:-$(tools/python-env.sh)}
tmp=$(mktemp -d)
"$py" bags/make_cmd_vel.py "$tmp/cmd" "$speed" "$yaw"
"$bin_dir/swan-bag" play "$tmp/cmd" --loop --delay 0 --rate "${RTF:-1.0}" &
play=$!
"$bin_dir/swan-bag" record -o "$out" \
    --topics /clock /scan_front /scan_rear /odom /tf /tf_static /sim/people /goal_pose /sim/events /cmd_vel \
    --ros-args -p use_sim_time:=true 2>"$tmp/record.log" &
rec=$!
until grep -q "recording" "$tmp/record.log"; do sleep 0.1; done
sleep 2
"$bin_dir/headless_sim" --ros-args -p real_time_factor:="${RTF:-1.0}" -p episodes:=1 -p seed:="$seed" \
    -p sim.episode.time_limit_s:="$secs" -p sim.scene_file:="$scene" -p pause_between_episodes_s:=0.5
sleep 1
kill -INT "$rec"; wait "$rec" || true
kill -INT "$play"; wait "$play" || true
cat "$tmp/record.log" >&2
rm -rf "$tmp"
