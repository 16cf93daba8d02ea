# Everything goes through a project-local virtual environment, so the two quick-start
# commands work on a fresh machine with only Python 3.11+, make and pip.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup run demo test lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)

run: $(STAMP)
	$(BIN)/hrnav simulate

demo: run

# The test files run in parallel, one worker per core (at most 4: the suite's longest file
# bounds it anyway), each file on one worker so its module fixtures are built once.
test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python -m pytest -n auto --maxprocesses 4 --dist loadfile

bench: $(STAMP)
	$(BIN)/hrnav bench --json out/bench.json

clean:
	rm -rf $(VENV) .pytest_cache
