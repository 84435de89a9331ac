#!/usr/bin/env bash
# Create .venv (Python 3.11) if missing, install requirements.txt into it, install the
# `lowthrust` command (scripts/lowthrust) as .venv/bin/lowthrust, and put the checkout on the
# venv's sys.path (lowthrust-checkout.pth), so that `import lowthrust_core` works from any
# folder.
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
# The checkout on sys.path, by a path relative to site-packages (`../../../..`: site-packages
# is <checkout>/.venv/lib/python3.X/site-packages). Python's site module joins it to the
# site-packages folder as called and normalises it without resolving symlinks, so, like the
# command, a venv shared by several checkouts through .venv symlinks gives each its own. The
# entry comes after site-packages; PYTHONPATH (a sourced ROS install) and the current folder
# come first. Nothing else is installed: setup.py is the ROS package (colcon builds it).
site="$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_path("purelib"))')"
pth="$site/lowthrust-checkout.pth"
line="$("$VENV/bin/python" -c 'import os, sys; print(os.path.relpath(sys.argv[1], sys.argv[2]))' \
    "$PWD" "$site")"
want_pth="# lowthrust: the checkout that holds this venv (scripts/setup.sh)
$line"
if [[ ! -f "$pth" || "$(cat "$pth")" != "$want_pth" ]]; then
    printf '%s\n' "$want_pth" > "$pth"
fi
