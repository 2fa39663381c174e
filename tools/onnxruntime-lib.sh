#!/usr/bin/env bash
# Prints the path of the ONNX Runtime library (libonnxruntime.so.1.31.x) of the cached Python
# environment, creating or updating that environment first (tools/python-env.sh; the pinned
# onnxruntime wheel is in tools/requirements-test.txt). The weight policy loads it at run time:
#   export ORT_DYLIB_PATH="$(tools/onnxruntime-lib.sh)"
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
python="$("$here/python-env.sh")"
capi="$("$python" -c 'import os, onnxruntime; print(os.path.join(os.path.dirname(onnxruntime.__file__), "capi"))')"
lib="$(ls "$capi"/libonnxruntime.so.1.* 2>/dev/null | sort -V | tail -n 1 || true)"
if [ -z "$lib" ] || [ ! -f "$lib" ]; then
    echo "onnxruntime-lib.sh: no libonnxruntime.so.1.* in $capi" >&2
    exit 1
fi
echo "$lib"
