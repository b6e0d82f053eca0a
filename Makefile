# Every target sets up what it needs on a fresh machine, then does its job.
# TORCH_SPEC picks the torch build: the default is the CPU wheel; e.g. `make test TORCH_SPEC=torch` for a CUDA build.
PYTHON ?= python3
VENV ?= .venv
TORCH_SPEC ?= torch==2.13.0
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup test demo bench lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -c "import torch" 2>/dev/null || $(BIN)/python -m pip install --quiet "$(TORCH_SPEC)"
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

setup: $(STAMP)

# The docstrings' examples run in their own pass: one --doctest-modules run over tests/ too would import
# the several conftest.py files as doctest modules, whose names clash.
# The tests run one torch thread each (tests/conftest.py), so pytest-xdist spreads them over the cores.
test: $(STAMP)
	$(BIN)/python -m pytest -q --benchmark-skip -n auto --dist loadfile
	$(BIN)/python -m pytest -q --benchmark-skip -n auto --doctest-modules mestereo

demo: $(STAMP)
	$(BIN)/mestereo demo

bench: $(STAMP)
	OMP_WAIT_POLICY=PASSIVE OMP_NUM_THREADS=2 $(BIN)/python -m pytest benchmarks -q -s --benchmark-only --benchmark-columns=min,median,rounds

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) build *.egg-info outputs multirun .pytest_cache .benchmarks
