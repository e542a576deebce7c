# The two commands of the README: `make demo` (the end-to-end run) and `make test`.
# Both create .venv on first use and install what they need; torch is pinned to
# torch==2.13.0 first (the project registry's CPU build; on plain PyPI see docs/getting_started.md).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp

.PHONY: demo test lint typecheck bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e ".[dev,notebooks,bench]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/wheelsense demo --out report

test: $(STAMP)
	$(BIN)/ruff check estimation perception decision tests benchmarks examples tools
	$(BIN)/mypy estimation perception decision tests/typecheck/user_code.py
	$(BIN)/pytest -n 2 -q

lint: $(STAMP)
	$(BIN)/ruff check .

bench: $(STAMP)
	$(BIN)/python -m benchmarks.run_all

clean:
	rm -rf $(VENV) report .pytest_cache .mypy_cache .ruff_cache
