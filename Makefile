# Quick start: `make demo` runs one nominal handoff episode, `make test` runs the test suite.
# Both create .venv on first use (Python 3.11+), installing the exact versions in requirements.lock
# (hash-checked, from PyPI). `make lock` re-resolves the lock after a change to pyproject.toml,
# keeping every pin it can; `make lock-upgrade` takes the newest releases the ranges allow;
# `make lock-check` (run by CI) fails when the lock no longer matches pyproject.toml.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl

LOCK := requirements.lock
LOCK_ARGS := pyproject.toml --extra dev --extra ray --group build --python-version 3.11 --universal \
	--generate-hashes --custom-compile-command "make lock" --quiet
# The benchmarks' extra (Open3D, ~0.5 GB) has a lock of its own, constrained to the main lock's
# pins: `make bench` installs it on top; tests and CI never need it.
BENCH_LOCK := requirements-bench.lock
BENCH_LOCK_ARGS := pyproject.toml --extra dev --extra ray --extra bench --group build \
	--python-version 3.11 --universal --generate-hashes -c $(LOCK) \
	--custom-compile-command "make lock" --quiet

.PHONY: demo test check format lint type bench clean lock lock-upgrade lock-check bench-env kernels

# The venv's own pip installs the lock (hashes required), then the project itself without
# dependencies or build isolation: its build backend is the locked setuptools.
$(BIN)/.installed: pyproject.toml $(LOCK)
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --require-hashes --no-deps -r $(LOCK)
	$(BIN)/pip install --quiet --no-deps --no-build-isolation -e .
	$(BIN)/pip check
	touch $@

# The lock targets need only the locked uv, not an install that matches pyproject.toml (after an
# edit to pyproject.toml the old lock no longer satisfies it): order-only on the venv's uv.
$(BIN)/uv:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --require-hashes --no-deps -r $(LOCK)

lock: | $(BIN)/uv
	$(BIN)/uv pip compile $(LOCK_ARGS) -o $(LOCK)
	$(BIN)/uv pip compile $(BENCH_LOCK_ARGS) -o $(BENCH_LOCK)

lock-upgrade: | $(BIN)/uv
	$(BIN)/uv pip compile $(LOCK_ARGS) --upgrade -o $(LOCK)
	$(BIN)/uv pip compile $(BENCH_LOCK_ARGS) --upgrade-package open3d -o $(BENCH_LOCK)

# Re-resolves into a copy of the lock (uv keeps the copy's pins where they still satisfy
# pyproject.toml), so it differs only when pyproject.toml asks for something the lock lacks.
lock-check: | $(BIN)/uv
	@tmp=$$(mktemp) && cp $(LOCK) $$tmp && $(BIN)/uv pip compile $(LOCK_ARGS) -o $$tmp \
	  && if diff -u $(LOCK) $$tmp > $$tmp.diff; then echo "$(LOCK) matches pyproject.toml"; \
	  else cat $$tmp.diff; echo "$(LOCK) is out of date with pyproject.toml: run make lock" >&2; exit 1; fi
	@tmp=$$(mktemp) && cp $(BENCH_LOCK) $$tmp && $(BIN)/uv pip compile $(BENCH_LOCK_ARGS) -o $$tmp \
	  && if diff -u $(BENCH_LOCK) $$tmp > $$tmp.diff; then echo "$(BENCH_LOCK) matches pyproject.toml"; \
	  else cat $$tmp.diff; echo "$(BENCH_LOCK) is out of date: run make lock" >&2; exit 1; fi

demo: $(BIN)/.installed
	$(BIN)/jarvis-mj episode --scenario nominal --seed 0 --rrd out/nominal_seed0.rrd --json out/nominal_seed0.json

# numba compiles the kernels into a cache beside their modules: once, here, before the test suite
# starts processes in parallel (each would compile them on its own; about 100 s of one core), and
# again only when a kernel module changes (jarvis_mj/warmup.py).
KERNELS := $(wildcard perception/_*.py jarvis_mj/*/_*_kernels.py planner/*/_*_kernels.py)
$(BIN)/.kernels: $(BIN)/.installed $(KERNELS)
	$(BIN)/python -m jarvis_mj.warmup
	touch $@

kernels: $(BIN)/.kernels

test: $(BIN)/.kernels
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

# Open3D needs Debian's libusb-1.0-0 to import (apt-get install libusb-1.0-0).
$(BIN)/.bench-installed: $(BIN)/.installed $(BENCH_LOCK)
	$(BIN)/pip install --quiet --require-hashes --no-deps -r $(BENCH_LOCK)
	$(BIN)/pip check
	touch $@

bench-env: $(BIN)/.bench-installed

bench: $(BIN)/.bench-installed
	$(BIN)/python bench/perception.py
	$(BIN)/python bench/planner.py
	$(BIN)/python bench/loop.py

clean:
	rm -rf $(VENV) out build *.egg-info
