# `make demo` and `make test` set everything up; `make install` only creates .venv.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= demo-out
export NUMBA_CACHE_DIR ?= $(CURDIR)/.numba-cache
export MPLBACKEND ?= Agg

.PHONY: install demo demo-full test lint bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

install: $(STAMP)

# the synthetic twin of one user (6 ADLs x 3 trials), the start of the README's video example
twin.h5: | $(STAMP)
	$(BIN)/shared-control generate --out $@ --n-subjects 1 --n-trials 3

# the demo's own output folder is replaced on every run
demo: $(STAMP)
	$(BIN)/shared-control demo --out $(OUT) --n-jobs 2 --force

# the same with the difficulty sweep and the integration experiment's streamed replay
demo-full: $(STAMP)
	$(BIN)/shared-control demo --out $(OUT) --n-jobs 2 --force --full

test: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks

bench: $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[test,bench]"
	$(BIN)/python benchmarks/hdc_ops.py

clean:
	rm -rf $(VENV) $(OUT) .numba-cache .pytest_cache .ruff_cache twin.h5
