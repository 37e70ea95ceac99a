# Everything a fresh machine needs: `make demo` and `make test` install on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# The CPU build of torch, installed first: an unpinned torch would pull a multi-GB CUDA build.
TORCH := torch==2.13.0

.PHONY: install test unit-tests docs examples wheel-check demo lint fuzz bench clean clean-cache

$(STAMP): pyproject.toml Makefile
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q $(TORCH)
	$(BIN)/python -m pip install -q -e ".[dev,bench,ray]"
	# pyfuzzylite (the deploy tests' FLL/FIS engine) declares numpy<2 but runs on numpy 2
	$(BIN)/python -m pip install -q --no-deps "pyfuzzylite>=8"
	touch $(STAMP)

install: $(STAMP)

# The README's test command (CI runs exactly this): the unit tests, the docs (warnings are errors),
# the examples, and the built wheel in a fresh virtualenv outside the repository. The wheel check
# needs nothing of .venv, so it runs beside .venv's install (one pip each, on the two cores), not
# beside the unit tests. (Running the docs and examples beside the unit tests was
# measured slower: the examples then compete with the tests.)
test:
	$(MAKE) -j2 --output-sync=target unit-tests wheel-check
	$(MAKE) docs examples

# `sb3-hfql compile` first: numba's cache filled once, so the test processes load the kernels
# instead of each compiling them (tests/test_precompile.py checks that it reaches every kernel).
unit-tests: $(STAMP)
	$(BIN)/sb3-hfql compile
	$(BIN)/python -m pytest tests -n 2

docs: $(STAMP)
	$(BIN)/python -m sphinx -W --keep-going -q -b html docs docs/_build/html

examples: $(STAMP)
	$(BIN)/python examples/run_all.py

wheel-check:
	bash scripts/check_wheel.sh "$(PY)" "$(TORCH)"

# The loaders' fuzz test on fresh random cases (the test command runs a fixed seed).
FUZZ_EXAMPLES ?= 20
fuzz: $(STAMP)
	SB3_HFQL_FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) $(BIN)/python -m pytest tests/test_fuzz_files.py tests/test_deploy_fuzz.py -n 2

# The long runs behind the README's figures (hours on two cores; one heavy run at a time).
bench: $(STAMP)
	$(BIN)/python benchmarks/paper_table1.py
	$(BIN)/python benchmarks/kernel_costs.py
	$(BIN)/python benchmarks/sb3_quality.py
	$(BIN)/python benchmarks/classic_control.py --workers 1
	$(BIN)/python benchmarks/vs_baselines.py --workers 1
	$(BIN)/python benchmarks/tabular.py
	$(BIN)/python benchmarks/tabular_defaults.py --phase tune --workers 1 --candidates "q100 (0.2's default);q0;q1;q0, eps 1 over 50 %;q100, eps 1 over 50 %"
	$(BIN)/python benchmarks/tabular_defaults.py --phase report --workers 1 --candidates "q100 (0.2's default);q1"
	$(BIN)/python benchmarks/first_use.py
	$(BIN)/python benchmarks/lane_keeping_holdout.py
	$(BIN)/python benchmarks/episode_ends.py --config tuned,default --workers 1
	$(BIN)/python benchmarks/levers.py --workers 1
	$(BIN)/python benchmarks/external_tasks.py --workers 1

demo: $(STAMP)
	$(BIN)/python -m sb3_hfql.demo

lint: $(STAMP)
	$(BIN)/ruff check sb3_hfql envs tests benchmarks examples
	$(BIN)/ruff format --check sb3_hfql envs tests benchmarks examples
	$(BIN)/mypy sb3_hfql
	$(BIN)/mypy envs

clean: clean-cache
	rm -rf $(VENV) build dist *.egg-info docs/_build

# numba's caches beside the sources (a kernel inlined from another file is not checked for changes)
clean-cache:
	find sb3_hfql benchmarks examples tests -name '*.nbi' -delete -o -name '*.nbc' -delete
