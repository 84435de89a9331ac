# lowthrust: make setup | test | test-fast | run | bench (see README.md).
SHELL := /bin/bash
PYTHON := .venv/bin/python

export ROS_PYTHON_CHECK_FIELDS := 1
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST

.PHONY: setup test test-fast run bench

setup:
	@bash scripts/setup.sh

test: setup
	$(PYTHON) -m pytest test/ -q

# The developer's loop: physics, derivative, spec and style checks; no solve of more than a
# few seconds (marker slow) and nothing of ROS (marker ros). Markers: test/conftest.py.
test-fast: setup
	$(PYTHON) -m pytest test/ -q -m 'not slow and not ros'

# The main job: build both packages (lowthrust_interfaces, lowthrust_ros) with colcon into
# out/ws (scripts/build.sh), start the node as `ros2 run` would (executable
# and installed params file through the ament index), request the default transfer, print the
# summary JSON, keep the node serving until Ctrl-C. `make run RUN_ARGS=--once` exits after
# the first result (exit code 0 when it was solved). Build output goes to stderr.
WS := out/ws
run: setup
	@mkdir -p $(WS) && touch out/AMENT_IGNORE  # ament_flake8 skips the build copies
	@bash scripts/build.sh $(WS) 1>&2
	@. $(WS)/install/setup.bash && $(WS)/install/lowthrust_ros/lib/lowthrust_ros/main_job $(RUN_ARGS)

bench: setup
	$(PYTHON) bench/run.py
