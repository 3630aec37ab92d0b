# Set-up and the two main jobs.  Needs only Python 3.10+ and make; the
# virtual environment lives in .venv and is rebuilt when pyproject.toml changes.
#
#   make reproduce  installs the runtime and the fast extra (numba) only, then
#                   compiles the fast engine once (ahead of time) and runs
#                   `manipctl reproduce`;
#   make test       adds the test, notebook and docs extras (jupyter, sphinx,
#                   playwright: over 1 GB) and runs the test suite.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
EXTRAS ?= test,notebooks,docs,fast,sweep,robots

.PHONY: setup setup-runtime warmup reproduce test test-fast docs bench clean

# The runtime (numpy, scipy, control, matplotlib, sympy, tqdm, pillow) and
# numba, then the fast engine compiled once, so that the first fast run
# pays no compile.
setup-runtime: $(VENV)/.runtime

$(VENV)/.runtime: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[fast]"
	@echo "compiling the fast engine, once per installation..."
	$(BIN)/python -c "from manipctl.sim.warmup import warmup; print(f'compiled in {warmup():.0f} s')"
	touch $@

# Everything: the runtime plus the test, notebook and docs extras.
setup: $(VENV)/.installed

$(VENV)/.installed: $(VENV)/.runtime pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[$(EXTRAS)]"
	touch $@

# Compile (or re-validate the cache of) the fast engine again, e.g. after
# editing a law.
warmup: setup-runtime
	$(BIN)/python -c "from manipctl.sim.warmup import warmup; print(f'warm-up {warmup():.1f} s')"

reproduce: setup-runtime
	$(BIN)/manipctl reproduce

# The suite's files spread over one worker process a core (at most 4; each
# file on one worker, the longest first: see tests/conftest.py).
PARALLEL ?= -n auto --maxprocesses 4 --dist loadgroup --no-loadscope-reorder

test: setup
	$(BIN)/python -m pytest $(PARALLEL)

# The quick part of the suite (no lesson executed, no docs build): < 3 min.
test-fast: setup
	$(BIN)/python -m pytest $(PARALLEL) -m "not slow"

docs: setup
	PYTHON=$(BIN)/python bash docs/build.sh

bench: setup
	$(BIN)/python benchmarks/run.py
	$(BIN)/python benchmarks/cli_bench.py

# Every generated file: the virtual environment, the docs build and what it
# writes into docs/ (executed lessons, editions, API pages, the bad-input
# page, MathJax), the reproduce output, student editions, caches.
clean:
	rm -rf $(VENV) docs/_build docs/notebooks docs/api/generated docs/bad-input.md \
	       docs/_vendor docs/jupyter_execute docs/.jupyter_cache manipctl-output student \
	       manipctl.egg-info build .pytest_cache .hypothesis
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
