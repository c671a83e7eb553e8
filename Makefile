# Two set-up commands on a fresh machine: `make demo` and `make test`.
# Each creates the virtual environment it needs and installs the package into it.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
# Compiled numba kernels are cached under here, so that a second process starts in well under a
# second. This is a base folder: ccrobot keys each kernel module's cache by a hash of that
# module and the package modules it imports (.numba_cache/<hash>, see
# src/ccrobot/_numba_cache.py), so an edit recompiles the kernels that depend on it and no
# test runs stale compiled code.
export NUMBA_CACHE_DIR ?= $(CURDIR)/.numba_cache
# Python's bytecode cache on, whatever the shell says (an empty value is unset): each test
# process (two workers, the timing run, the CLI's subprocesses) would otherwise recompile and
# re-rewrite every module it imports; collecting the suite cost 8.1 s CPU without it, 3.4 s
# with it once the first process had written it
export PYTHONDONTWRITEBYTECODE :=

.PHONY: demo test lint bench mutants clean

# pip 26 first: the install's CPU is mostly pip resolving the dependencies (it weighs every
# file of every release on each project's index page), which pip 26 does in about two thirds
# of the time of the venv's own pip (23.2 with Python 3.11). The venv is made without pip and
# pip 26 installed by the pip wheel that Python bundles (run from the wheel, no bytecode),
# not by the venv's own pip and setuptools (compiled) then an upgrade; where Python bundles no
# wheel (Debian's python3-venv keeps them elsewhere), ensurepip installs the venv's pip first.
# `make .venv/.installed-dev` from fresh clones side by side (pip's cache warm, the same
# packages installed): 13.8 s of CPU (20.6 s wall) against 24.4 s (39.1 s) at load 5-6
BUNDLED_PIP = import ensurepip, pathlib; \
	print(next(iter(sorted((pathlib.Path(ensurepip.__file__).parent / "_bundled").glob("pip-*.whl"))), ""))
$(BIN)/python:
	$(PYTHON) -m venv --without-pip $(VENV)
	whl=$$($(BIN)/python -c '$(BUNDLED_PIP)'); \
	if [ -n "$$whl" ]; then $(BIN)/python "$$whl/pip" install --quiet --no-compile 'pip>=26,<27'; \
	else $(BIN)/python -m ensurepip --default-pip >/dev/null \
		&& $(BIN)/python -m pip install --quiet --no-compile 'pip>=26,<27'; fi

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

# no bytecode compiled at install: Python writes it at the first import of each module (the
# bytecode cache is on, above). Collecting the tests imports 960 of the ~7,200 installed modules
# (18 of 118 MB of source: 2.6 s of CPU to compile); compiling them all cost 37 s of CPU
# (compileall on both cores; pip compiles them one after another, 27 of its 61 s CPU)
$(VENV)/.installed-dev: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --no-compile -e '.[dev,fit,cluster,crosscheck,hardware,viz,interop]'
	touch $@ $(VENV)/.installed

demo: $(VENV)/.installed
	$(BIN)/ccrobot demo --out demo-output --force

lint: $(VENV)/.installed-dev
	$(BIN)/ruff check src tests
	$(BIN)/ruff format --check src tests
	$(BIN)/lint-imports

# ruff, the import-layer contract (pyproject.toml, [tool.importlinter]), then the tests and
# the docstring examples of every module (tests/test_docs.py)
# TEST_WORKERS: pytest-xdist workers, one per core of the 2-core machine (0: one process);
# --dist loadgroup with the groups of tests/conftest.py: each file's tests (and module
# fixtures) in one worker, the rod baseline's tests and the sensing files each in one worker
# (compiled and simulated once), queued slowest first (--no-loadscope-reorder keeps that order),
# the compile-once tests first: what their fresh processes compile is shared with the run's
# cache (tests/fresh_process.py), so the rod and the statics solve path compile once per run;
# then the CPU- and real-time budgets (marker timing) alone, in one process.
TEST_WORKERS ?= 2
test: $(VENV)/.installed-dev
	$(BIN)/ruff check src tests
	$(BIN)/lint-imports --no-cache
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadgroup --no-loadscope-reorder -m "not timing"
	$(BIN)/python -m pytest -q -p no:xdist -m timing

# The mutation check (tools/mutants.py, list in tools/mutants.toml): each planted physics bug in
# a scratch copy with a fresh numba cache, its relevant tests run against it, two at a time;
# report in mutants-output/. 11-20 min on the 2-core machine (docs/mutants.md); not part of
# `make test`.
mutants: $(VENV)/.installed-dev
	$(BIN)/python tools/mutants.py --jobs 2 --out mutants-output

bench: $(VENV)/.installed
	$(BIN)/ccrobot bench speed

clean:
	rm -rf $(VENV) .numba_cache demo-output mutants-output .pytest_cache
