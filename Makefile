# Two entry points for a fresh machine with Python 3.11:
#   make demo   builds .venv, plans a reorientation of a built-in YCB object, writes the
#               plan to results/demo/ and prints what the robot will do
#   make test   builds .venv and runs the test suite (what CI runs)
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	$(BIN)/pivotplan warm
	touch $(STAMP)

.PHONY: demo test lint typecheck test-minimal bench
demo: $(STAMP)
	$(BIN)/pivotplan plan ycb:035_power_drill --random --seed 1 --tilt-limit-deg 60 --out-dir results/demo

test: $(STAMP)
	$(BIN)/python -m pytest

lint: $(STAMP)
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

typecheck: $(STAMP)
	$(BIN)/mypy

# The core alone (`pip install .`, no extras) in a fresh environment: it must plan and
# check, and every command that needs an extra must say which one.
MIN_VENV := .venv-min
test-minimal:
	rm -rf $(MIN_VENV)
	$(PYTHON) -m venv $(MIN_VENV)
	$(MIN_VENV)/bin/pip install --quiet --upgrade pip
	$(MIN_VENV)/bin/pip install --quiet . pytest
	$(MIN_VENV)/bin/python -m pytest -p no:cacheprovider tests/test_minimal_install.py tests/test_layers.py
	rm -rf build src/*.egg-info

bench: $(STAMP)
	$(BIN)/python benchmarks/offline_model.py
	$(BIN)/python benchmarks/online_planning.py
