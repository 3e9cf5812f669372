# biped_gait_planner: set-up, run, test, benchmark, docs (`make help` lists every target).
# Everything runs from the project's own .venv, built from PyPI by `make venv`.

SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := help

ROOT := $(patsubst %/,%,$(dir $(abspath $(lastword $(MAKEFILE_LIST)))))
PYTHON ?= python3
VENV ?= $(ROOT)/.venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.biped_gait_planner.stamp
# Seconds one test may take before pytest-timeout fails it.
TEST_TIMEOUT ?= 300
# pytest-xdist workers (one per core here); each test file runs whole in one worker, so a
# file's node fixture is started once. PYTEST_WORKERS=0 runs the suite in one process.
PYTEST_WORKERS ?= 2
PYTEST_ARGS ?=

# DDS stays on this machine unless the caller opens it (e.g. ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET
# make run). Tests, benchmarks and the colcon check always use LOCALHOST (see their recipes).
ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export ROS_AUTOMATIC_DISCOVERY_RANGE
LOCAL := env ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

.PHONY: help venv run test test-loaded pytest bench colcon-check figures docs constraints clean

help:
	@echo 'make venv          create .venv from requirements.txt (PyPI) and install the package'
	@echo "make run           start the node gait_planner with config/table1.yaml (Ctrl-C stops;"
	@echo "                   ARGS='-p name:=value ...' passes parameters)"
	@echo 'make test          make pytest, then make colcon-check (fails if either fails)'
	@echo 'make test-loaded   make test with two CPU hogs running (a busy machine)'
	@echo 'make pytest        the whole pytest suite (PYTEST_ARGS=..., TEST_TIMEOUT=300)'
	@echo 'make colcon-check  colcon build + colcon test of the package in a temporary workspace'
	@echo 'make bench         benchmarks (bench/run.py), results in bench/results.json'
	@echo '                   (BENCH_ONLY=plan,node runs those modules, the others carried over)'
	@echo 'make soak          1 kHz with recording for SOAK_MINUTES (10): RSS, drift, lateness'
	@echo 'make figures       the paper figures, the walk animation and the 3D walk in docs/figures'
	@echo 'make docs          regenerate the parameter table of docs/node.md'
	@echo 'make constraints   re-pin constraints.txt from a fresh venv'
	@echo 'make clean         remove .venv, build, install, log and caches'
	@echo 'make help          this list'

venv: $(STAMP)

# Rebuilt only when the requirements or the package metadata change.
$(STAMP): requirements.txt constraints.txt setup.py setup.cfg package.xml
	@echo '== make venv: building $(VENV) from PyPI (the first time: 3-5 minutes)'
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@echo '== installing requirements.txt (pinned by constraints.txt)'
	$(PY) -m pip install --disable-pip-version-check --progress-bar off -r requirements.txt \
	  | { grep -v '^Requirement already satisfied' || true; }
	@echo '== installing biped_gait_planner (editable)'
	$(PY) -m pip install --disable-pip-version-check -q --no-deps --no-build-isolation -e .
	@# setup.cfg puts the console scripts in lib/biped_gait_planner (the ament layout that
	@# `ros2 run` needs); link them into the venv's bin as well, for make run and the tests.
	@for script in gait_planner biped_gait; do \
	  if [ -x $(VENV)/lib/biped_gait_planner/$$script ]; then \
	    ln -sf $(VENV)/lib/biped_gait_planner/$$script $(VENV)/bin/$$script; fi; done
	@test -x $(VENV)/bin/gait_planner && test -x $(VENV)/bin/biped_gait
	@touch $@

# ARGS: more ROS arguments, e.g. make run ARGS='-p stream.rate_hz:=1000.0'. The log lines
# carry severity and node name only (RCUTILS_CONSOLE_OUTPUT_FORMAT, unless the caller sets it).
ARGS ?=
run: export RCUTILS_CONSOLE_OUTPUT_FORMAT ?= [{severity}] [{name}]: {message}
run: $(STAMP)
	@echo '== make run: gait_planner with config/table1.yaml $(ARGS) (Ctrl-C to stop)'
	cd $(ROOT) && $(VENV)/bin/gait_planner --ros-args --params-file config/table1.yaml $(ARGS)

# Both parts run; the target fails if either failed.
test: $(STAMP)
	@rc=0; $(MAKE) --no-print-directory pytest || rc=1; \
	  $(MAKE) --no-print-directory colcon-check || rc=1; exit $$rc

# The suite must stay green on a busy machine: make test with both cores kept busy.
test-loaded: $(STAMP)
	@echo '== make test-loaded: make test with two CPU hogs running'
	@hogs=''; for i in 1 2; do (while :; do :; done) & hogs="$$hogs $$!"; done; \
	  trap 'kill $$hogs 2>/dev/null' EXIT; $(MAKE) --no-print-directory test

pytest: $(STAMP)
	cd $(ROOT) && $(LOCAL) $(PY) -m pytest test -q --timeout=$(TEST_TIMEOUT) --durations=15 \
	  -n $(PYTEST_WORKERS) --dist loadfile $(PYTEST_ARGS)

bench: $(STAMP)
	cd $(ROOT) && $(LOCAL) $(PY) bench/run.py $(if $(BENCH_ONLY),--only $(BENCH_ONLY))

colcon-check: $(STAMP)
	cd $(ROOT) && $(LOCAL) VENV=$(VENV) TEST_TIMEOUT=$(TEST_TIMEOUT) .ci/colcon-check

figures: $(STAMP)
	cd $(ROOT) && $(VENV)/bin/biped_gait figures --out docs/figures

# The parameter table of docs/node.md, from PARAMETER_SPECS and NODE_ONLY_SPECS.
docs: $(STAMP)
	cd $(ROOT) && $(PY) -m biped_gait_planner.paramdoc docs/node.md

# Re-pin every transitive dependency from a fresh venv (after changing requirements.txt).
constraints:
	rm -rf /tmp/biped_gait_constraints_venv
	$(PYTHON) -m venv /tmp/biped_gait_constraints_venv
	grep -v '^-c ' requirements.txt > /tmp/biped_gait_requirements.txt
	/tmp/biped_gait_constraints_venv/bin/pip install -q -r /tmp/biped_gait_requirements.txt
	{ echo '# Every package in the venv of `make venv`, pinned (pip freeze of a fresh install of'; \
	  echo '# requirements.txt). Regenerate: make constraints'; \
	  /tmp/biped_gait_constraints_venv/bin/pip freeze --all | grep -v "^pip=="; } > constraints.txt
	rm -rf /tmp/biped_gait_constraints_venv

clean:
	rm -rf $(VENV) build install log *.egg-info .pytest_cache .hypothesis

# Long reliability run (issue 5), by hand: 1 kHz with recording, RSS and stamp drift every 10 s.
# SOAK_MINUTES=3 make soak for a shorter run.
SOAK_MINUTES ?= 10
.PHONY: soak
soak: $(STAMP)
	cd $(ROOT) && $(LOCAL) $(PY) bench/soak.py --minutes $(SOAK_MINUTES)
