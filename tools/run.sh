#!/usr/bin/env bash
# The main job (README): builds Swan and runs the whole stack against the headless simulator,
# every node its own process over DDS (`swan sim`), then prints each episode's metrics and
# writes a picture, a bag and the logs of each run under runs/.
#
#   tools/run.sh [swan sim options]      e.g. tools/run.sh --scene test2_crowd --runs 3
#
# Defaults: scene 3 (test3_indoor), 1 episode, 3x real time, on the DDS domain in
# ROS_DOMAIN_ID (so `ros2 topic echo /cmd_vel` in another terminal sees it); `--isolated` runs
# it in a private network namespace instead. `tools/run.sh --help` lists the options.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
cargo build --release --locked -p swan --bins
# The ONNX Runtime library for the weight policy (PyPI onnxruntime in the cached environment);
# a user's own ORT_DYLIB_PATH wins.
if [ -z "${ORT_DYLIB_PATH:-}" ]; then
    ORT_DYLIB_PATH="$(tools/onnxruntime-lib.sh)"
    export ORT_DYLIB_PATH
fi
exec "${CARGO_TARGET_DIR:-target}/release/swan" sim "$@"
