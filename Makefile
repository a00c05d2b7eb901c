# The two set-up commands of the README: `make demo` and `make test`.
# Each creates .venv when absent and installs what it needs. torch==2.13.0 (a CPU build on this
# machine's disk) goes in first, so nothing that depends on torch pulls a multi-GB CUDA build.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint bench install clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e ".[all,dev]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/gait demo

test: $(STAMP)
	$(BIN)/python -m pytest -n 2 --dist loadfile -q
	$(MAKE) lint

lint: $(STAMP)
	$(BIN)/ruff check gaitdata learners replay tests bench
	$(BIN)/mypy

bench: $(STAMP)
	for b in bench/bench_*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) .cache demo-output
