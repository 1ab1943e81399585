# The two commands of the README: `make repro` (set up, then run the whole pipeline) and
# `make test` (set up, then run the test suite). Both are idempotent: the virtual
# environment is rebuilt only when environment.lock or pyproject.toml is newer than it.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

# Pinned for determinism: BLAS threads, hash seed, fixed timestamps in written files.
export OMP_NUM_THREADS := 1
export OPENBLAS_NUM_THREADS := 1
export MKL_NUM_THREADS := 1
export PYTHONHASHSEED := 0
export SOURCE_DATE_EPOCH := 0
export MPLBACKEND := Agg
export PYDEVD_DISABLE_FILE_VALIDATION := 1
export PATH := $(CURDIR)/$(BIN):$(PATH)

.PHONY: setup repro test lint lock clean-venv bench lab browser

setup: $(STAMP)

$(STAMP): environment.lock pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --require-hashes -r environment.lock
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
	$(BIN)/python -m ipykernel install --sys-prefix --name python3 --display-name "Python 3 (thesis .venv)" > /dev/null
	$(BIN)/python -m thesis_lib.mapping.warmup
	$(BIN)/python -m compileall -q thesis_lib > /dev/null
	test -d .dvc || $(BIN)/dvc init --quiet
	touch $(STAMP)

# Regenerates every stage from the raw inputs (--force), so a fresh clone recomputes all
# results; they are deterministic, so the committed outputs and dvc.lock come back
# byte-identical. `dvc repro` alone re-runs only what changed.
repro: $(STAMP)
	$(BIN)/dvc repro --force
	$(BIN)/dvc status

test: $(STAMP) browser
	$(BIN)/ruff check thesis_lib tests benchmarks scripts
	$(BIN)/python -m pytest -n auto

bench: $(STAMP)
	for f in benchmarks/bench_*.py; do $(BIN)/python $$f || exit 1; done

# JupyterLab on the project's kernel. Notebooks opened here write to scratch/ (git-ignored),
# never to reports/ or data/. Jupyter refuses to run as root without --allow-root.
lab: $(STAMP)
	env -u MPLBACKEND $(BIN)/jupyter lab $(if $(filter 0,$(shell id -u)),--allow-root,)

# The browser test's Chromium, from the system packages. `make test` runs this first: as root
# it installs Debian's chromium when it is missing; otherwise it only says how to.
browser:
	@command -v chromium > /dev/null || command -v chromium-browser > /dev/null || \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get > /dev/null; then \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; \
	  else echo "no chromium: the browser test will be skipped (sudo apt-get install chromium)"; fi

lint: $(STAMP)
	$(BIN)/ruff check thesis_lib tests benchmarks scripts

# Regenerate environment.lock from pyproject.toml (needs uv: `pip install uv`).
lock:
	./scripts/lock.sh

clean-venv:
	rm -rf $(VENV)
