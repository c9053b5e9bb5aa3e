# orni -- the two README commands are `make run` (main job) and `make test`.
# Both create / refresh the project venv first (tools/bootstrap.py: idempotent,
# a second run rebuilds nothing and takes about a second).
SHELL  := /bin/bash
PYTHON ?= python3
VENV   ?= .venv
export ORNI_VENV := $(abspath $(VENV))
# DDS: every orni process applies orni_sim.ros.network itself (the loopback Fast DDS profile unless
# you set your own DDS environment; ORNI_DDS=open for a multi-host run; docs/networking.md).

# `make run ARGS="config/scenarios/foo.yaml -o out"`; default: the embedded default scenario
ARGS        ?=
PYTEST_ARGS ?= -q -ra

.PHONY: help venv run test test-fast bench check clean

help:
	@echo "make run    - set up the venv, then run the main job (orni run on the default scenario)"
	@echo "make test   - set up the venv, then run the test suite (all of it: unit, ros and slow)"
	@echo "make test-fast - the unit tests that are not slow: no ROS graph, no colcon build, no npm (the edit loop)"
	@echo "make bench  - run the benchmarks (benchmarks/bench_*.py), printing figures"
	@echo "make venv   - create / refresh .venv only (ROS 2 Kilted wheels, orni_msgs, ament index, ros2 shim)"
	@echo "make check  - report whether .venv is complete and up to date (changes nothing)"
	@echo "make clean  - delete .venv and colcon/pytest outputs"

venv:
	@$(PYTHON) tools/bootstrap.py

check:
	@$(PYTHON) tools/bootstrap.py --check

run: venv
	$(VENV)/bin/orni run $(ARGS)

# Each run: its own ROS_DOMAIN_ID (tests/conftest.py claims a free one), the loopback DDS
# profile (orni_sim.ros.network), and HOME/XDG dirs in a temp dir (rerun and ROS write there).
# The markers (unit | ros, slow) are assigned in tests/conftest.py; `make test` runs every test.
TEST_FAST_MARKERS := unit and not slow
define run_pytest
	@tmp=$$(mktemp -d -t orni-make-test.XXXXXX); trap 'rm -rf "$$tmp"' EXIT; \
	mkdir -p "$$tmp/.config" "$$tmp/.cache" "$$tmp/.local/share"; \
	HOME="$$tmp" XDG_CONFIG_HOME="$$tmp/.config" XDG_CACHE_HOME="$$tmp/.cache" XDG_DATA_HOME="$$tmp/.local/share" \
	  $(VENV)/bin/python -m pytest $(PYTEST_ARGS) $(1) tests
endef

test: venv
	$(call run_pytest,)

test-fast: venv
	$(call run_pytest,-m "$(TEST_FAST_MARKERS)")

bench: venv
	@shopt -s nullglob; scripts=(benchmarks/bench_*.py); \
	if [ -f benchmarks/run_all.py ]; then exec $(VENV)/bin/python benchmarks/run_all.py; fi; \
	if [ $${#scripts[@]} -eq 0 ]; then echo "make bench: no benchmarks/bench_*.py yet" >&2; exit 0; fi; \
	for s in "$${scripts[@]}"; do echo "== $$s"; $(VENV)/bin/python "$$s" || exit $$?; done

clean:
	rm -rf $(VENV) $(VENV).lock build install log .pytest_cache tests/foxglove/node_modules
	find . -path ./.git -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +
