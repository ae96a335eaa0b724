# fieldseek: `make demo` and `make test` are the Quickstart; both create .venv when absent.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
EXTRAS := dev,bench,envs

.PHONY: demo test lint bench figures clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[$(EXTRAS)]"
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/fieldseek run paper --out runs/demo --force

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy

test: lint
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

# Redraw docs/figures (the paper's Figs. 3-5 in a minute; the studies' figures take longer)
figures: $(STAMP)
	$(BIN)/python benchmarks/docs_figures.py --out docs/figures

clean:
	rm -rf runs .pytest_cache .mypy_cache .ruff_cache
