# raap — the two commands a fresh machine needs are `make demo` and `make test`; each does its own set-up.
SHELL := /bin/bash
CARGO ?= cargo
export RAAP_HOME ?= $(CURDIR)/.raap
# The set-up's export venv has numpy: tests that check our .npy/.pkl writers against real numpy use it.
export RAAP_NUMPY_PYTHON ?= $(RAAP_HOME)/cache/venv-onnx/bin/python
# The set-up's fixture venv has pyarrow: the LeRobot tests write their Parquet fixtures with it.
export RAAP_PYARROW_PYTHON ?= $(RAAP_HOME)/cache/venv-fixtures/bin/python
# The analysts' venv (pylance, lancedb, duckdb, moto): the Lance dataset tests open what raap publishes with it.
export RAAP_ANALYST_PYTHON ?= $(RAAP_HOME)/cache/venv-analysts/bin/python
# The set-up's MCAP venv has the reference mcap reader: the daemon's tests validate its episode logs with it.
export RAAP_MCAP_PYTHON ?= $(RAAP_HOME)/cache/venv-mcap/bin/python
# The set-up's franka-sim venv and its offline FR3 model: the daemon's Franka tests start the simulator with them.
export RAAP_FRANKA_SIM_PYTHON ?= $(RAAP_HOME)/cache/venv-franka-sim/bin/python
export RAAP_FR3_MJCF ?= $(RAAP_HOME)/cache/venv-franka-sim/fr3/fr3.xml
# The set-up's Ray venv: the pipelines' scale-out tests start a real local Ray cluster with it.
export RAAP_RAY_PYTHON ?= $(RAAP_HOME)/cache/venv-ray/bin/python

.PHONY: setup demo test build lint bench clean-home

## Install system packages, native libraries, models and test photos (idempotent; seconds when done).
setup:
	python3 scripts/setup.py

## The main job on the embedded default data (see README: what it runs today).
demo: setup
	$(CARGO) build --workspace --bins
	scripts/demo.sh

## Every test of the workspace, on the real models.
test: setup
	$(CARGO) nextest run --workspace --no-fail-fast

build: setup
	$(CARGO) build --workspace --all-targets

lint:
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings

## Remove everything set-up installed (the next `make setup` installs it again).
clean-home:
	rm -rf .raap
