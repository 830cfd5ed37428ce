# Two commands on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3.11
VENV   ?= .venv
BIN    := $(VENV)/bin

.PHONY: demo test lint install install-test clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip

install: $(BIN)/python
	$(BIN)/pip install -e '.[opensim]'

install-test: $(BIN)/python
	$(BIN)/pip install -e '.[test,opensim]'

# The main job on the embedded default. Until the tuner exists: the model proof (the
# project's model against OpenSim's own numbers), then one predictive solve.
demo: install
	$(BIN)/gaittune check model --states 100
	$(BIN)/gaittune solve --weights muscle_activity=1 --mesh 25 --out out/demo

lint: install-test
	$(BIN)/ruff check solver tuner api studies tests
	$(BIN)/mypy

test: install-test lint
	$(BIN)/pytest

clean:
	rm -rf $(VENV) build *.egg-info
