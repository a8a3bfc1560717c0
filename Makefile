# Two commands on a fresh machine: `make demo` (the main job) and `make test` (the tests).
# Everything lives in .venv, built on first use from requirements*.txt.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
PRESET ?= fig4
DURATION ?= 10
PYTEST_ARGS ?=

# DDS stays on this machine; the wheels keep their ament index inside the venv.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export AMENT_PREFIX_PATH := $(abspath $(VENV))$(if $(AMENT_PREFIX_PATH),:$(AMENT_PREFIX_PATH))
export PYTHONDONTWRITEBYTECODE := 1

.PHONY: venv demo test test-fast lint reproduce node-graph interfaces docs bench colcon clean

venv: $(STAMP)

$(STAMP): requirements.txt requirements-dev.txt setup.py setup.cfg package.xml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --upgrade pip
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -r requirements-dev.txt
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps -e .
	touch $@

# The main job: plant and controller in closed loop over DDS, on the paper's defaults.
demo: $(STAMP)
	$(BIN)/planar_arm demo --preset $(PRESET) --duration $(DURATION) $(if $(RECORD),--record $(RECORD)) \
	    $(if $(MODE),--mode $(MODE)) $(if $(NAMESPACE),--namespace $(NAMESPACE)) \
	    $(if $(PARAMS_FILE),--params-file $(PARAMS_FILE)) $(if $(COMPOSED),--composed)

# Two workers (pytest-xdist), each on a ROS domain of its own; a file runs whole on one worker.
# `test` runs every tier; `test-fast` the offline and in-process ROS ones (tiers: test/tiers.py).
TEST_WORKERS ?= 2
PYTEST := $(BIN)/python -m pytest -p no:cacheprovider -n $(TEST_WORKERS) --dist loadgroup
test: $(STAMP)
	$(PYTEST) $(PYTEST_ARGS)

test-fast: $(STAMP)
	$(PYTEST) -m 'not process and not linter and not slow' $(PYTEST_ARGS)

lint: $(STAMP)
	$(BIN)/flake8 planar_arm_sim controllers launch test setup.py
	$(BIN)/python -m pydocstyle --convention=pep257 \
	    --add-ignore=D100,D101,D102,D103,D104,D105,D106,D107,D203,D212,D404 \
	    --match='.*\.py' planar_arm_sim controllers launch test setup.py

# The paper's seven cases: docs/reproduce/ (table + figures, shown in README.md; committed).
reproduce: $(STAMP)
	$(BIN)/planar_arm reproduce --out docs/reproduce

# docs/node_graph.png: the nodes' topics, services and parameters, read from the nodes.
node-graph: $(STAMP)
	$(BIN)/python -m planar_arm_sim.tools.node_graph --out docs/node_graph.png

# README.md's interface tables (parameters, topics, services, exit codes, CLI), from the code.
interfaces: $(STAMP)
	$(BIN)/python -m planar_arm_sim.tools.interface_tables

docs: reproduce node-graph interfaces

# Every hot path against its floor (law cost, offline, DDS lockstep and realtime, batch);
# writes BENCHMARKS.md. Runs on ROS_DOMAIN_ID if set, else claims a free one; about 5 minutes.
bench: $(STAMP)
	$(BIN)/planar_arm bench $(if $(QUICK),--quick)

clean:
	rm -rf $(VENV) build install log out
