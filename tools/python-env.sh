#!/usr/bin/env bash
# Creates (once) and updates the cached Python virtual environment the tests use, and prints
# its python. The cache lives outside the checkout so fresh clones and CI runs reuse it.
#   SWAN_VENV      where the environment lives (default: ~/.cache/swan/venv)
#   REQUIREMENTS   extra requirement files to install, space separated
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
venv="${SWAN_VENV:-$HOME/.cache/swan/venv}"
reqs=("$here/requirements-test.txt" ${REQUIREMENTS:-})
stamp="$venv/.swan-requirements"
want="$(cat "${reqs[@]}" | sha256sum | cut -d' ' -f1)"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv" >&2
fi
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
    "$venv/bin/python" -m pip install -q --disable-pip-version-check --upgrade pip >&2
    for r in "${reqs[@]}"; do
        "$venv/bin/python" -m pip install -q --disable-pip-version-check -r "$r" >&2
    done
    echo "$want" >"$stamp"
fi
echo "$venv/bin/python"
