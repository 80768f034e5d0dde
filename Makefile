# The project's commands. `make run` is the main job, `make test` runs the tests.
SHELL := /bin/bash
.DEFAULT_GOAL := help
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
RUN = source ./env.sh &&

SCENARIO ?= case1_wave
CONTROLLER ?= mpc_apso_ntsmc
MODE ?= graph
OUT ?=
SEEDS ?= 10
JOBS ?= 2
FAST ?=
# make paper runs in process unless MODE=graph is given (MODE's file default is for make run)
PAPER_MODE = $(if $(filter command line environment,$(origin MODE)),$(MODE),inprocess)
NAMESPACE ?=

.PHONY: help setup test test-fast lint typecheck run paper bench sweep tune clean

help:
	@echo "make setup  - create .venv (pinned deps) and colcon-build the workspace"
	@echo "make run    - run one scenario [SCENARIO= CONTROLLER= MODE=graph|inprocess|realtime OUT= NAMESPACE=]"
	@echo "make paper  - the paper's 6 scenarios x controllers over SEEDS swarm seeds and the"
	@echo "              robustness scenarios; rewrites docs/RESULTS.md and README's results"
	@echo "              [SEEDS=10 JOBS=2 FAST=1 (no bags, no figures) MODE= OUT=]"
	@echo "make test   - run the test suite"
	@echo "make test-fast - the test suite without the slow modules (closed-loop runs, sweeps)"
	@echo "make bench  - run the benchmarks [OUT=]"
	@echo "make sweep  - Monte Carlo sweep on Dask [SPEC=smoke|seeds|robustness|path WORKERS= SCHEDULER= OUT= ARGS=--resume]"
	@echo "make tune   - Optuna gain tuning on Dask [SPEC=tune_ntsmc|path WORKERS= SCHEDULER= OUT= TRIALS=]"
	@echo "make lint   - ruff check (src tests scripts)"
	@echo "make typecheck - mypy on the libraries (mypy.ini)"

setup:
	@./scripts/setup.sh

test: setup
	@$(RUN) python -m pytest tests -q -p no:cacheprovider

test-fast: setup
	@$(RUN) python -m pytest tests -q -p no:cacheprovider -m "not slow"

lint: setup
	@$(RUN) ruff check src tests scripts

typecheck: setup
	@$(RUN) mypy --config-file mypy.ini

run: setup
	@$(RUN) python -m auv_bringup.run --scenario "$(SCENARIO)" --controller "$(CONTROLLER)" \
	  --mode "$(MODE)" $(if $(OUT),--out "$(OUT)") $(if $(NAMESPACE),--namespace "$(NAMESPACE)")

paper: setup
	@$(RUN) out="$(if $(OUT),$(OUT),bags/paper_$$(date +%Y%m%d-%H%M%S))" && \
	  python -m auv_bringup.paper --mode "$(if $(filter graph,$(PAPER_MODE)),graph,inprocess)" \
	    --seeds "$(SEEDS)" --jobs "$(JOBS)" $(if $(FAST),--metrics-only) --out "$$out/tables" && \
	  python -m auv_bringup.paper --robust --jobs "$(JOBS)" $(if $(FAST),--metrics-only) \
	    --out "$$out/robust" && \
	  $(if $(filter graph,$(PAPER_MODE)),echo "graph mode: docs/RESULTS.md not rewritten",\
	  python scripts/results_doc.py "$$out/tables" --robustness "$$out/robust")

bench: setup
	@$(RUN) out="$(if $(OUT),$(OUT),bags/bench_$$(date +%Y%m%d-%H%M%S))" && \
	  python -m auv_bringup.bench --out "$$out" && python scripts/bench_doc.py "$$out/bench.json"

SPEC ?=
WORKERS ?=
SCHEDULER ?=
TRIALS ?=
ARGS ?=
_DASK = $(if $(WORKERS),--workers "$(WORKERS)") $(if $(SCHEDULER),--scheduler "$(SCHEDULER)") \
  $(if $(OUT),--out "$(OUT)")

sweep: setup
	@$(RUN) python -m auv_bringup.sweep "$(or $(SPEC),smoke)" $(_DASK) $(ARGS)

tune: setup
	@$(RUN) python -m auv_bringup.tune "$(or $(SPEC),tune_ntsmc)" $(_DASK) \
	  $(if $(TRIALS),--trials "$(TRIALS)") $(ARGS)

clean:
	rm -rf build install log
