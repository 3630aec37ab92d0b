# Minimal Makefile for the manipctl docs (the real work is in build.sh).
PYTHON ?= python

.PHONY: html clean
html:
	PYTHON=$(PYTHON) ./build.sh

clean:
	rm -rf _build notebooks jupyter_execute api/generated bad-input.md _vendor
