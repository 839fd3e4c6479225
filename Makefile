# hexpipe: two commands set everything up on a fresh machine.
#   make demo   - the main job on built-in defaults
#   make test   - the test suite (fast; `make test-slow` adds the slow ones)
PY      ?= python3
VENV    ?= .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed

.PHONY: demo test test-slow install system-deps lint bench clean pipeline

# System packages: libosmesa6 (headless rendering), openssh-server + rsync (deploy tests).
system-deps:
	@bash scripts/system_deps.sh

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	@$(BIN)/pip install -q --upgrade pip
	@# The CPU torch wheel first: an unpinned torch would pull a multi-GB CUDA build.
	@$(BIN)/pip install -q torch==2.13.0
	@$(BIN)/pip install -q -e '.[all,dev]'
	@touch $(STAMP)

install: $(STAMP)

demo: system-deps install
	@MUJOCO_GL=egl $(BIN)/python -m hexpipe.demo

test: system-deps install
	@MUJOCO_GL=egl $(BIN)/pytest

test-slow: system-deps install
	@MUJOCO_GL=egl $(BIN)/pytest -m slow

# The DVC pipeline (dvc.yaml) on the tiny parameters in params*.yaml: a few minutes on 2 cores.
# A second run does nothing unless code or parameters changed (`$(BIN)/dvc status` says what).
pipeline: system-deps install
	@PATH="$(abspath $(BIN)):$$PATH" MUJOCO_GL=egl $(BIN)/dvc repro

lint: install
	@$(BIN)/ruff check hexpipe tests benchmarks
	@$(BIN)/lint-imports

bench: install
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) runs build dist *.egg-info
