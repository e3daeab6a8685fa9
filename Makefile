# Thin wrappers over the `grassland` CLI. The virtual environment is built on first use, from the
# lock (uv.lock): a fresh clone installs exactly the versions CI last passed with.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
# uv itself is pinned (and hash-checked) in tools/uv-requirements.txt and lives in its own folder,
# so a sync of the project's venv never removes it
TOOLS  := .tools
UV     := $(TOOLS)/bin/uv
UV_ENV := UV_PROJECT_ENVIRONMENT=$(abspath $(VENV))

N          ?= 8
SET        ?= small
RUNS       ?= 3
ALGORITHMS ?=
TIME_LIMIT ?= 600
# pytest workers of the quick tests: one per core
JOBS       ?= auto
LATEST     ?= /tmp/grassland-latest-venv

.PHONY: venv lock test test-slow test-latest test-random lint unit exact compare bench verdicts gap-check clean

venv: $(STAMP)

$(UV): tools/uv-requirements.txt
	$(PYTHON) -m venv $(TOOLS)
	$(TOOLS)/bin/pip install --quiet --require-hashes -r tools/uv-requirements.txt
	touch $(UV)

# --locked: fails (instead of silently re-resolving) when pyproject.toml and uv.lock disagree
$(STAMP): pyproject.toml uv.lock $(UV)
	$(UV_ENV) $(UV) sync --quiet --locked --compile-bytecode --extra dev --python $(PYTHON)
	@# numba compiles each kernel once per machine, here, not in a user's first solve or run
	$(BIN)/python -m grassland.app.compile -q
	touch $(STAMP)

# refresh the lock from the newest releases pyproject.toml admits; commit it on its own, with the reason
lock: $(UV)
	$(UV) lock --upgrade

lint: $(STAMP)
	$(BIN)/ruff check grassland formulations heuristics baselines benchmarks tools tests examples
	$(BIN)/mypy grassland formulations heuristics baselines benchmarks tools
	$(BIN)/python tools/lint_imports.py

# the project's own bytecode, written even where PYTHONDONTWRITEBYTECODE is set (as on this
# machine and its CI): the tests start a few hundred Python processes (CLI calls, campaign
# workers, plugin runs), and each would otherwise compile the project's 23,000 lines from source
# again (about 0.2 s of CPU each). Incremental: only files edited since are compiled again.
BYTECODE := $(BIN)/python -m compileall -q -j 0 grassland formulations heuristics baselines benchmarks tools examples
# pytest then keeps its rewritten test modules too (it writes none under PYTHONDONTWRITEBYTECODE)
PYTEST   := PYTHONDONTWRITEBYTECODE= $(BIN)/python -m pytest

unit: $(STAMP)
	@$(BYTECODE) > /dev/null
	$(PYTEST) -q -m "not slow" -n $(JOBS)

# the gap gate and the long cross-checks (tests/slow and tests marked slow); CI runs them too
test-slow: $(STAMP)
	@$(BYTECODE) > /dev/null
	$(PYTEST) -q -m slow -n $(JOBS)

test: lint unit

# the quick tests in a random order (pytest-randomly; SEED=N repeats one order): shakes out tests
# that pass only after, or before, another one
SEED ?= random
test-random: $(STAMP)
	@$(BYTECODE) > /dev/null
	$(PYTEST) -q -m "not slow" -n $(JOBS) -o addopts="-ra" $(if $(filter random,$(SEED)),,--randomly-seed=$(SEED))

# the same lint and tests in a throwaway venv of the newest releases (not the lock): an upstream
# break shows up here as a lock to refresh, not as a red CI. Not part of .ci/run.
test-latest: $(UV)
	rm -rf $(LATEST)
	$(UV) venv --quiet --python $(PYTHON) $(LATEST)
	$(UV) pip install --quiet --python $(LATEST)/bin/python --upgrade -e ".[dev]"
	$(MAKE) lint unit BIN=$(LATEST)/bin STAMP=$(LATEST)/bin/python

exact: $(STAMP)
	$(BIN)/grassland exact-set --set small --n $(N) --time-limit $(TIME_LIMIT) --out-dir results/exact

compare: $(STAMP)
	$(BIN)/grassland compare --set $(SET) $(if $(filter command line,$(origin N)),--n $(N),) --runs $(RUNS) $(if $(ALGORITHMS),--algorithms $(ALGORITHMS),) --out-dir results

bench: $(STAMP)
	$(BIN)/python -m benchmarks --out-dir results/bench

# the claims page from the committed tables and the readings factorial (the heavy runs behind
# them stay manual: python -m benchmarks.readings runs, benchmarks.verdicts heldout / budgets)
verdicts: $(STAMP)
	$(BIN)/python -m benchmarks.verdicts factorial
	$(BIN)/python -m benchmarks.verdicts page

gap-check: $(STAMP)
	$(BIN)/python -m pytest -q tests/slow/test_gap_gate.py

clean:
	rm -rf $(VENV) $(TOOLS) .pytest_cache .mypy_cache .ruff_cache
