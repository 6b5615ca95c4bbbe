# The two commands of the README. Both set up what is missing first (tools/setup.sh).
PYTHON ?= python3
VENV := .venv
export PATH := $(CURDIR)/$(VENV)/bin:$(PATH)

.PHONY: setup test test-fast demo clean

setup:
	@PYTHON=$(PYTHON) bash tools/setup.sh

# The whole suite, slow integration tests included (CI runs this).
test: setup
	$(VENV)/bin/python -m pytest

# Everything but the tests marked slow.
test-fast: setup
	$(VENV)/bin/python -m pytest -m "not slow"

demo: setup
	$(VENV)/bin/python tools/demo.py

clean:
	rm -rf $(VENV) .cache/logs src/*/build src/*/*.egg-info
