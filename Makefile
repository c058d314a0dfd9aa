# Quick start: `make demo` runs one nominal handoff episode, `make test` runs the test suite.
# Both create .venv on first use (Python 3.11+, pip from PyPI).
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl

.PHONY: demo test check format lint type bench clean

$(BIN)/.installed: pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev,ray]'
	touch $@

demo: $(BIN)/.installed
	$(BIN)/jarvis-mj episode --scenario nominal --seed 0 --rrd out/nominal_seed0.rrd --json out/nominal_seed0.json

test: $(BIN)/.installed
	$(BIN)/python -m pytest -q

lint: $(BIN)/.installed
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(BIN)/.installed
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

type: $(BIN)/.installed
	$(BIN)/mypy

check: lint type test

bench: $(BIN)/.installed
	$(BIN)/python bench/perception.py
	$(BIN)/python bench/planner.py
	$(BIN)/python bench/loop.py

clean:
	rm -rf $(VENV) out build *.egg-info
