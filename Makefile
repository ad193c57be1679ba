# Two commands for a fresh machine: `make run` and `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
RUNTIME := $(VENV)/.runtime
STAMP := $(VENV)/.installed
ROBOT ?= puma600
ERRORS ?= $(wildcard config/errors/$(ROBOT).yaml)
DEMO ?= 1

.PHONY: install run test lint bench clean

# What running needs (requirements.txt and the package, its C extension built in place),
# then the test tools (requirements-test.txt).
install: $(STAMP)

$(RUNTIME): requirements.txt pyproject.toml setup.py package.xml scrpe_ros/evaluation/_native.c
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -r requirements.txt
	$(BIN)/pip install --quiet --no-deps --no-build-isolation -e .
	touch $@

$(STAMP): $(RUNTIME) requirements-test.txt
	$(BIN)/pip install --quiet -r requirements-test.txt
	touch $@

# scrpe_node for $(ROBOT) with $(ERRORS) (default: the shipped config/errors/$(ROBOT).yaml
# if there is one; ERRORS= for none), fed by scrpe_demo unless
# DEMO=0; the node logs a status line a second. Ctrl-C stops both.
run: $(RUNTIME)
	@export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; demo=; \
	if [ "$(DEMO)" != 0 ]; then \
		$(BIN)/scrpe_demo --ros-args -p robot:=$(ROBOT) & demo=$$!; \
	fi; \
	trap 'if [ -n "$$demo" ]; then kill $$demo 2>/dev/null; wait $$demo; fi' EXIT; \
	trap : INT TERM; \
	$(BIN)/scrpe_node --ros-args -p robot:=$(ROBOT) $(if $(ERRORS),-p errors_file:=$(ERRORS))

test: install
	$(BIN)/python -m pytest -q -rs test

lint: install
	$(BIN)/python -m pytest -q test/test_flake8.py test/test_pep257.py

# Every figure beside its peer, measured in one run; writes docs/performance.md.
bench: install
	$(BIN)/scrpe bench --markdown docs/performance.md --force

clean:
	rm -rf $(VENV) build install log *.egg-info
