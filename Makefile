# cotcal — every target depends on `setup`, so a fresh clone needs no other step.
SHELL := /bin/bash
VENV  := .venv
PY    := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# The environment is uv.lock, installed exactly (`uv sync --frozen`); `make lock` refreshes it.
# --compile-bytecode: uv does not write .pyc files otherwise, and every test worker and cotcal
# subprocess of a fresh clone then compiles numpy, scipy, pandas, sklearn... on import (~30 %
# more CPU in the first test run).
UV_VERSION := 0.13.8
UV    := .uv/bin/uv
export UV_PROJECT_ENVIRONMENT := $(abspath $(VENV))
export UV_PYTHON_DOWNLOADS := never
# Test workers: one per core (worksteal: an idle worker takes tests queued on the busy one); the
# LIGGGHTS processes of all workers share the cores (COTCAL_SLOTS_DIR, set in tests/conftest.py).
TEST_JOBS ?= $(shell nproc 2>/dev/null || echo 2)
CASE  ?= cases/cotton.toml
OUT   ?= campaigns/cotton

.PHONY: setup test bench lint lock audit-tolerances calibrate reproduce clean

setup: $(STAMP)

$(UV):
	python3 -m venv .uv && .uv/bin/python -m pip install -q --disable-pip-version-check uv==$(UV_VERSION)

$(STAMP): pyproject.toml uv.lock | $(UV)
	@command -v liggghts >/dev/null 2>&1 || { \
	  echo "installing LIGGGHTS (Debian package liggghts)"; \
	  $(if $(filter 0,$(shell id -u)),,sudo) apt-get update -qq && \
	  $(if $(filter 0,$(shell id -u)),,sudo) env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq liggghts; }
	$(UV) sync --frozen --compile-bytecode --extra test --extra dask --python python3
	@touch $(STAMP)

# Refresh the lock to the newest releases, then run the suite on it before committing uv.lock.
lock: $(UV)
	$(UV) lock --upgrade --python python3
	$(MAKE) test

test: setup
	$(VENV)/bin/ruff check cotcal tests
	$(PY) -m pytest -q -n $(TEST_JOBS) --dist worksteal --durations=10 tests

bench: setup
	$(PY) tests/bench/run_bench.py

lint: setup
	$(VENV)/bin/ruff check cotcal tests

# Comparisons whose verdict hangs on the last bits (a difference within 1e-7 of its tolerance).
audit-tolerances: setup
	$(PY) -m pytest -q -p tests.tolerance_audit -m 'not liggghts' tests

# REPRODUCE=quick (default): spread validation scaled down and labelled; REPRODUCE=full: hours.
REPRODUCE ?= quick
reproduce: setup
	$(VENV)/bin/cotcal reproduce $(CASE) --out $(OUT) $(if $(filter full,$(REPRODUCE)),--full,)

calibrate: setup
	$(VENV)/bin/cotcal run drop $(CASE) --out $(OUT)/drop

clean:
	rm -rf $(VENV) .uv campaigns .pytest_cache
