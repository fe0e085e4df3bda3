# od-grasp: the commands a newcomer needs. Everything runs from .venv, which `make setup` creates.
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export PIP_DISABLE_PIP_VERSION_CHECK := 1

SEED ?= 0
OBJECTS ?= 6
BENCH_OUT ?= results/bench
PYTEST_ARGS ?=

.PHONY: setup test lint demo bench bench-core clean

setup:
	@bash tools/setup.sh

lint: setup
	$(VENV)/bin/ruff check src tests tools

test: setup lint
	$(PY) -m pytest -q $(PYTEST_ARGS)

demo: setup
	$(PY) -m od_grasp_planner.ros.demo --objects $(OBJECTS) --seed $(SEED)

bench: setup
	$(VENV)/bin/od-bench --objects 3 4 5 6 --scenes 50 --methods od gr --seed $(SEED) --workers 2 --out $(BENCH_OUT)

bench-core: setup
	$(PY) -m od_grasp_planner.core_benchmark
	$(PY) -m od_grasp_planner.robot_benchmark

clean:
	rm -rf build .pytest_cache .ruff_cache
