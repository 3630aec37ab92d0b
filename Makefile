# Set-up and the two main jobs.  Needs only Python 3.10+ and make; the
# virtual environment lives in .venv and is rebuilt when pyproject.toml changes.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
EXTRAS ?= test,notebooks,docs,fast

.PHONY: setup reproduce test docs bench clean

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[$(EXTRAS)]"
	touch $@

reproduce: setup
	$(BIN)/manipctl reproduce

test: setup
	$(BIN)/python -m pytest

docs: setup
	PYTHON=$(BIN)/python bash docs/build.sh

bench: setup
	$(BIN)/python benchmarks/run.py

clean:
	rm -rf $(VENV) docs/_build manipctl-output
