#!/usr/bin/env bash
# Create .venv (Python 3.11) if missing and install requirements.txt into it.
# Idempotent and quick when up to date: a stamp in .venv records the hash of the
# requirements.txt last installed; nothing is done while it matches.
# Override the interpreter with PYTHON=/path/to/python3.11 scripts/setup.sh.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

VENV=.venv
STAMP="$VENV/.requirements.sha256"
PYTHON="${PYTHON:-python3.11}"
want="$(sha256sum requirements.txt | cut -d' ' -f1)"

if [[ -x "$VENV/bin/python" && -f "$STAMP" && "$(cat "$STAMP")" == "$want" ]]; then
    exit 0
fi
if [[ ! -x "$VENV/bin/python" ]]; then
    if ! command -v "$PYTHON" > /dev/null; then
        echo "setup: $PYTHON not found (set PYTHON=... to a Python 3.11 interpreter)" >&2
        exit 1
    fi
    echo "setup: creating $VENV with $("$PYTHON" --version 2>&1)" >&2
    "$PYTHON" -m venv "$VENV"
fi
echo "setup: installing requirements.txt into $VENV" >&2
"$VENV/bin/python" -m pip install --disable-pip-version-check --quiet -r requirements.txt
echo "$want" > "$STAMP"
