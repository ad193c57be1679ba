# Two commands for a fresh machine: `make run` and `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
ROBOT ?= puma600
ERRORS ?= config/errors/puma600.yaml
DEMO ?= 1

.PHONY: install run test lint bench clean

install: $(STAMP)

$(STAMP): requirements.txt setup.py package.xml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -r requirements.txt
	$(BIN)/pip install --quiet --no-deps --no-build-isolation -e .
	touch $(STAMP)

run: install
	$(BIN)/scrpe derive $(ROBOT) --order 2 --show T0N dT1

test: install
	$(BIN)/python -m pytest -q test

lint: install
	$(BIN)/python -m pytest -q test/test_flake8.py test/test_pep257.py

bench: install
	$(BIN)/scrpe bench

clean:
	rm -rf $(VENV) build install log *.egg-info
