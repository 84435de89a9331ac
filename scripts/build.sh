#!/usr/bin/env bash
# Build lowthrust_interfaces and lowthrust_ros with colcon into the workspace WS
# (default out/ws): WS/install/setup.bash then gives the environment to run them.
# Needs cmake and a C/C++ compiler (lowthrust_interfaces generates C and C++ type support).
# AMENT_PREFIX_PATH gains the venv: the ROS wheels install their CMake configs under
# <venv>/share/<pkg>/cmake, and colcon-ros turns AMENT_PREFIX_PATH into CMAKE_PREFIX_PATH.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
python="${PYTHON:-$repo/.venv/bin/python}"
ws="${1:-$repo/out/ws}"
venv="$("$python" -c 'import sys; print(sys.prefix)')"
export AMENT_PREFIX_PATH="$venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
exec "$python" -m colcon --log-base "$ws/log" build --paths "$repo" "$repo/lowthrust_interfaces" \
    --build-base "$ws/build" --install-base "$ws/install"
