#!/usr/bin/env bash
# Trains the weight policy (train/ppo.py) over the Rust closed loop.
#   tools/train.sh --episodes 2000 --envs 2 --seed 1 --out train/runs/v1     # train (ppo.py args)
#   tools/train.sh --export train/runs/v1/checkpoint.pt --out train/runs/v1/policy.onnx
#   tools/train.sh --select train/runs/v1 --from 800   # rank checkpoints in validation worlds
# Creates (once) the training venv from tools/requirements-train.txt, builds the swan_gym
# extension (maturin develop --release) into it, then runs ppo.py (or export.py).
#   SWAN_TRAIN_VENV   the venv (default ~/.cache/swan/venv-train)
#   CARGO_TARGET_DIR  shared cargo target dir (default: this checkout's target/)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
venv="${SWAN_TRAIN_VENV:-$HOME/.cache/swan/venv-train}"
req="$here/requirements-train.txt"
stamp="$venv/.swan-requirements"
want="$(sha256sum "$req" | cut -d' ' -f1)"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv" >&2
fi
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
    "$venv/bin/python" -m pip install -q --disable-pip-version-check --upgrade pip >&2
    "$venv/bin/python" -m pip install -q --disable-pip-version-check -r "$req" >&2
    echo "$want" >"$stamp"
fi
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/target}"
(cd "$root/train/swan_gym" && VIRTUAL_ENV="$venv" PATH="$venv/bin:$PATH" \
    "$venv/bin/maturin" develop --release --quiet >&2)
if [ "${1:-}" = "--export" ]; then
    shift
    exec "$venv/bin/python" "$root/train/export.py" "$@"
fi
if [ "${1:-}" = "--select" ]; then
    shift
    exec "$venv/bin/python" "$root/train/select_checkpoint.py" "$@"
fi
exec "$venv/bin/python" "$root/train/ppo.py" "$@"
