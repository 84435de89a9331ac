#!/usr/bin/env bash
# Create .venv (Python 3.11) if missing, install requirements.txt into it, and install the
# `lowthrust` command (scripts/lowthrust) as .venv/bin/lowthrust.
# Idempotent and quick when up to date: a stamp in .venv records the hash of the
# requirements.txt last installed; pip is not run while it matches.
# Override the interpreter with PYTHON=/path/to/python3.11 scripts/setup.sh.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

VENV=.venv
STAMP="$VENV/.requirements.sha256"
PYTHON="${PYTHON:-python3.11}"
want="$(sha256sum requirements.txt | cut -d' ' -f1)"

if [[ ! -x "$VENV/bin/python" || ! -f "$STAMP" || "$(cat "$STAMP")" != "$want" ]]; then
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
fi
# The command finds its checkout from the path it is called by (see scripts/lowthrust), so
# the same file serves every checkout, also when several share one venv.
if ! cmp -s scripts/lowthrust "$VENV/bin/lowthrust"; then
    install -m 755 scripts/lowthrust "$VENV/bin/lowthrust"
fi
