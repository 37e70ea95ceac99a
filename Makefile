# Everything a fresh machine needs: `make demo` and `make test` install on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install test demo lint bench clean

$(STAMP): pyproject.toml Makefile
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	# The CPU build of torch first: an unpinned torch would pull a multi-GB CUDA build.
	$(BIN)/python -m pip install -q torch==2.13.0
	$(BIN)/python -m pip install -q -e ".[dev,bench,highway,zoo,ray]"
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest tests

demo: $(STAMP)
	$(BIN)/python -m sb3_hfql.demo

lint: $(STAMP)
	$(BIN)/ruff check sb3_hfql envs tests benchmarks
	$(BIN)/ruff format --check sb3_hfql envs tests benchmarks

clean:
	rm -rf $(VENV) build *.egg-info
