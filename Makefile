# cotcal — every target depends on `setup`, so a fresh clone needs no other step.
SHELL := /bin/bash
VENV  := .venv
PY    := $(VENV)/bin/python
STAMP := $(VENV)/.installed
CASE  ?= cases/cotton.toml
OUT   ?= campaigns/cotton

.PHONY: setup test bench lint calibrate reproduce clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	@command -v liggghts >/dev/null 2>&1 || { \
	  echo "installing LIGGGHTS (Debian package liggghts)"; \
	  $(if $(filter 0,$(shell id -u)),,sudo) apt-get update -qq && \
	  $(if $(filter 0,$(shell id -u)),,sudo) env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq liggghts; }
	@test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test,dask]'
	@touch $(STAMP)

test: setup
	$(VENV)/bin/ruff check cotcal tests
	$(PY) -m pytest -q tests

bench: setup
	$(PY) tests/bench/run_bench.py

lint: setup
	$(VENV)/bin/ruff check cotcal tests

# REPRODUCE=quick (default): spread validation scaled down and labelled; REPRODUCE=full: hours.
REPRODUCE ?= quick
reproduce: setup
	$(VENV)/bin/cotcal reproduce $(CASE) --out $(OUT) $(if $(filter full,$(REPRODUCE)),--full,)

calibrate: setup
	$(VENV)/bin/cotcal run drop $(CASE) --out $(OUT)/drop

clean:
	rm -rf $(VENV) campaigns .pytest_cache
