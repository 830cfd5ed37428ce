# Two commands on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3.11
VENV   ?= .venv
BIN    := $(VENV)/bin

.PHONY: demo test lint install install-test clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip

install: $(BIN)/python
	$(BIN)/pip install -e .

install-test: $(BIN)/python
	$(BIN)/pip install -e '.[test,opensim]'

# The main job on the embedded default (SQLite): a small real study with two workers,
# then its report. Run again, it resumes the same study (nothing is solved twice).
DEMO_STORAGE := sqlite:///out/demo/demo.db
demo: install
	$(BIN)/gaittune tune studies/demo.yaml --workers 2 --storage $(DEMO_STORAGE)
	$(BIN)/gaittune report --storage $(DEMO_STORAGE) --study demo --out out/demo/report
	@echo "report in out/demo/report; dashboard: $(BIN)/gaittune dashboard --storage $(DEMO_STORAGE)"

lint: install-test
	$(BIN)/ruff check solver tuner api studies tests
	$(BIN)/mypy

test: install-test lint
	$(BIN)/pytest

clean:
	rm -rf $(VENV) build *.egg-info
