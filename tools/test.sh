#!/usr/bin/env bash
# The test command (README): sets up everything the tests need on a fresh machine, then runs
# the whole test suite. Safe to run again; the Python environment is cached outside the checkout.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

need_pkgs=()
command -v unshare >/dev/null || need_pkgs+=(util-linux)
command -v ip >/dev/null || need_pkgs+=(iproute2)
command -v python3 >/dev/null || need_pkgs+=(python3 python3-venv)
if [ ${#need_pkgs[@]} -gt 0 ]; then
    if [ "$(id -u)" = 0 ]; then
        apt-get update -qq && apt-get install -y -qq "${need_pkgs[@]}"
    else
        echo "missing: ${need_pkgs[*]} (install them, or run as root)" >&2
        exit 1
    fi
fi

# Independent implementations the tests compare against (rosbags, Cyclone DDS, mcap).
SWAN_PYTHON="$(tools/python-env.sh)"
export SWAN_PYTHON
# The ONNX Runtime library the weight policy loads (from the same environment's onnxruntime wheel).
ORT_DYLIB_PATH="$(tools/onnxruntime-lib.sh)"
export ORT_DYLIB_PATH

# DDS tests run in their own network namespaces; say early if this machine cannot make them.
if ! unshare -n true 2>/dev/null; then
    echo "unshare -n fails here: the DDS tests need to create network namespaces (run as root)" >&2
    exit 1
fi

cargo test --workspace --locked "$@"

# The gymnasium environment over the PyO3 extension (check_env, vector env determinism).
tools/test-train-env.sh
