# drift: reproduction of "Nonlinear model predictive control for autonomous vehicle drifting".
# GNU make.  `make help` lists the targets.

PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.drift-installed
LOCK := environment.lock
PIP_TOOLS := pip-tools==7.7.0
NOTEBOOKS := $(sort $(wildcard notebooks/[0-9][0-9]_*.ipynb))
NBCONVERT_FLAGS := --to notebook --execute --inplace \
	--ExecutePreprocessor.record_timing=False --ExecutePreprocessor.timeout=1800
PIP_COMPILE_FLAGS := --generate-hashes --allow-unsafe --all-extras --all-build-deps \
	--strip-extras --no-emit-index-url --no-emit-trusted-host --no-emit-find-links

# OpenBLAS (NumPy's, and CasADi's under IPOPT) and NumPy's own loops pick their kernels by CPU (AVX2 or AVX-512),
# and the kernels round differently, so that IPOPT and the SQP would take different paths on hard steps from one
# machine to the next.  Pinning the AVX2 kernels, which every x86-64 CPU since 2013 runs, makes them the same on all
# (on a CPU without AVX-512 NumPy's pin is a silent ImportWarning).  See docs/determinism.md.
ifeq ($(shell uname -m),x86_64)
export OPENBLAS_CORETYPE ?= Haswell
export NPY_DISABLE_CPU_FEATURES ?= X86_V4 AVX512_ICL AVX512_SPR
endif

# One OpenBLAS thread per process: the controllers' matrices are small, and OpenBLAS's threads cost more than they
# save on them (docs/determinism.md).  joblib's workers already run with one thread each, and the benchmark sets it
# itself.  A thread count can change the rounding of the larger products (the DMDc fits), so the stored notebook
# outputs assume this setting.
export OPENBLAS_NUM_THREADS ?= 1

.DEFAULT_GOAL := help
.PHONY: help venv figures report test lint format bench lock clean distclean FORCE

help: ## List the targets.
	@echo "drift — reproduction of 'Nonlinear model predictive control for autonomous vehicle drifting'"
	@echo
	@echo "  make figures    execute every notebook (notebooks/NN_*.ipynb, two at a time, 09 alone), then write paper/REPRODUCTION.md"
	@echo "  make test       lint (ruff check), then the library tests and the notebook output checks (pytest, nbval-lax)"
	@echo "  make report     write paper/REPRODUCTION.md from paper/claims.json and figures/results.json"
	@echo "  make lint       ruff check and ruff format --check over drift/ and tests/"
	@echo "  make format     ruff format and ruff check --fix over drift/ and tests/"
	@echo "  make bench      python -m drift.bench (the solve-time benchmark against peers)"
	@echo "  make venv       create $(VENV) from $(LOCK) (with PYTHON=$(PYTHON)) and install drift in editable mode"
	@echo "  make lock       re-resolve $(LOCK) from pyproject.toml (pinned, with hashes)"
	@echo "  make clean      remove generated figures, the report and caches (keeps notebooks and $(VENV))"
	@echo "  make distclean  clean, and remove $(VENV)"

venv: $(STAMP) ## Create the virtual environment from the lock.

$(STAMP): $(LOCK) pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --require-hashes -r $(LOCK)
	$(BIN)/python -m pip install --no-deps --no-build-isolation -e .
	touch $@

# `make figures` runs the notebooks FIGURES_JOBS at a time (their sweeps have worker processes of their own, so
# that both cores stay busy), the costliest first; notebook 09 measures solve times and runs alone, after the
# others.  Notebook 07 reads notebook 06's DMDc model from figures/results.json, so it waits for 06.
# Each notebook's line gives its wall time and the CPU time of its processes, its kernel's workers included
# (tools/timed.py); the notebooks' CPU time over the FIGURES_JOBS cores bounds how soon they can all be done.
FIGURES_JOBS ?= 2
RUN_DIR := .cache/figures
TIMING_NOTEBOOKS := $(filter notebooks/09_%,$(NOTEBOOKS))
FIRST_NOTEBOOKS := $(filter notebooks/08_% notebooks/10_%,$(NOTEBOOKS))
OTHER_NOTEBOOKS := $(filter-out $(TIMING_NOTEBOOKS) $(FIRST_NOTEBOOKS),$(NOTEBOOKS))
run_of = $(patsubst notebooks/%.ipynb,$(RUN_DIR)/%.run,$(1))

figures: $(STAMP) ## Execute all notebooks (two at a time, 09 alone), normalize them, write the report.
	@set -e; rm -rf $(RUN_DIR); mkdir -p $(RUN_DIR); start=$$(date +%s); \
	$(MAKE) --no-print-directory -j$(FIGURES_JOBS) $(call run_of,$(FIRST_NOTEBOOKS) $(OTHER_NOTEBOOKS)); \
	$(if $(TIMING_NOTEBOOKS),$(MAKE) --no-print-directory $(call run_of,$(TIMING_NOTEBOOKS));) \
	echo "== all notebooks: $$(( $$(date +%s) - start )) s, $$($(BIN)/python tools/timed.py --total $(RUN_DIR)/*.time) s of CPU time"
	$(if $(NOTEBOOKS),$(BIN)/python tools/normalize_notebooks.py $(NOTEBOOKS))
	$(BIN)/python -m drift.report

$(RUN_DIR)/%.run: notebooks/%.ipynb FORCE
	@echo "== executing notebooks/$*.ipynb"; \
	if ! (cd notebooks && MPLBACKEND=Agg ../$(BIN)/python ../tools/timed.py ../$(RUN_DIR)/$*.time -- \
		../$(BIN)/jupyter nbconvert $(NBCONVERT_FLAGS) $*.ipynb) > $(RUN_DIR)/$*.log 2>&1; \
	then cat $(RUN_DIR)/$*.log; echo "   notebooks/$*.ipynb FAILED"; exit 1; fi; \
	read wall cpu < $(RUN_DIR)/$*.time; echo "   notebooks/$*.ipynb: $$wall s, $$cpu s of CPU time"; touch $@

$(RUN_DIR)/07_koopman_mpc.run: $(RUN_DIR)/06_dmdc.run

FORCE:

report: $(STAMP) ## Only write paper/REPRODUCTION.md.
	$(BIN)/python -m drift.report

test: $(STAMP) ## Lint, library tests and notebook checks (the notebooks write into a scratch copy, not figures/).
	$(BIN)/ruff check drift tests
	@set -e; scratch=$$(mktemp -d); trap 'rm -rf "$$scratch"' EXIT; \
	cp -r paper "$$scratch"/; mkdir -p "$$scratch/figures"; \
	if [ -f figures/results.json ]; then cp figures/results.json "$$scratch/figures/"; fi; \
	DRIFT_ROOT="$$scratch" MPLBACKEND=Agg $(BIN)/python -m pytest tests $(if $(NOTEBOOKS),--nbval-lax $(NOTEBOOKS))

lint: $(STAMP) ## ruff check and format check.
	$(BIN)/ruff check drift tests
	$(BIN)/ruff format --check drift tests

format: $(STAMP) ## ruff format, then ruff check --fix.
	$(BIN)/ruff format drift tests
	$(BIN)/ruff check --fix drift tests

bench: $(STAMP) ## The solve-time benchmark (quick mode; BENCH_FLAGS=--full for the paper's scenarios).
	$(BIN)/python -m drift.bench $(BENCH_FLAGS)

lock: ## Re-resolve environment.lock (keeps existing pins; bootstraps pip-tools if needed).
	@set -e; \
	if [ -x $(BIN)/pip-compile ]; then \
		$(BIN)/pip-compile $(PIP_COMPILE_FLAGS) -o $(LOCK) pyproject.toml; \
	else \
		tmp=$$(mktemp -d); trap 'rm -rf "$$tmp"' EXIT; \
		$(PYTHON) -m venv "$$tmp/venv"; \
		"$$tmp/venv/bin/python" -m pip install --quiet $(PIP_TOOLS); \
		"$$tmp/venv/bin/pip-compile" $(PIP_COMPILE_FLAGS) -o $(LOCK) pyproject.toml; \
	fi

clean: ## Remove generated outputs and caches (not the notebooks).
	rm -f figures/*.pdf figures/*.png figures/results.json figures/.results.json.lock paper/REPRODUCTION.md
	rm -rf .pytest_cache .hypothesis .cache build
	find . -path ./$(VENV) -prune -o \( -name __pycache__ -o -name .ipynb_checkpoints \) -type d -print -exec rm -rf {} +

distclean: clean ## Also remove the virtual environment.
	rm -rf $(VENV) *.egg-info
