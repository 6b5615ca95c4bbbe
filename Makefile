# The two commands of the README. Both set up what is missing first (tools/setup.sh).
PYTHON ?= python3
VENV := .venv

.PHONY: setup setup-tests test test-fast demo clean

setup:
	@PYTHON=$(PYTHON) bash tools/setup.sh

# The set-up and what only the tests need: Debian's headless Chromium, which loads the
# analysis's index.html.
setup-tests:
	@PYTHON=$(PYTHON) VSR_SETUP_TESTS=1 bash tools/setup.sh

# The whole suite, slow integration tests included (CI runs this).
test: setup-tests
	$(VENV)/bin/python -m pytest

# Everything but the tests marked slow.
test-fast: setup-tests
	$(VENV)/bin/python -m pytest -m "not slow"

# A small complete evolution on the distributed system (recorder, archive, assigner,
# manager, a learner and a worker per core, each in its own process; 16-17 s here on a
# quiet day), then its best robot re-simulated from the bag and drawn into
# runs/demo/best.gif. It prints where its results are; runs/demo is made anew.
demo: setup
	rm -rf runs/demo
	$(VENV)/bin/vsr-launch --task steps --strategy best-many --pop 6 --gens 3 --evals 10 --n0 4 \
		--seed 1 --out runs/demo
	$(VENV)/bin/vsr-replay robot runs/demo/bag --best --render runs/demo/best.gif

clean:
	rm -rf $(VENV) .cache/logs src/*/build src/*/*.egg-info
