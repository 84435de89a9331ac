# lowthrust: make setup | test | run | bench (see README.md).
SHELL := /bin/bash
PYTHON := .venv/bin/python

export ROS_PYTHON_CHECK_FIELDS := 1
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST

.PHONY: setup test run bench

setup:
	@bash scripts/setup.sh

test: setup
	$(PYTHON) -m pytest test/ -q

run: setup
	$(PYTHON) -m lowthrust_core solve config/transfers/seed_om_20rev.yaml

bench: setup
	$(PYTHON) bench/bench_power_limited.py
