#!/usr/bin/env bash
# Builds the swan_gym extension (debug profile) into the test venv and runs train/tests.
# Needs gymnasium, maturin and pytest in the test venv (tools/requirements-test.txt).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
py="${SWAN_PYTHON:-$("$here/python-env.sh")}"
venv="$(cd "$(dirname "$py")/.." && pwd)"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/target}"
(cd "$root/train/swan_gym" && VIRTUAL_ENV="$venv" PATH="$venv/bin:$PATH" \
    "$venv/bin/maturin" develop --quiet >&2)
cd "$root"
exec "$py" -m pytest -q train/tests "$@"
