# hawkmoth-gym: build, test and lint entry points. `make help` lists the targets.
#
# Everything Python runs inside the local virtualenv .venv, which `make venv` creates and
# fills with the exact pins of requirements/*.txt. Nothing installed by hand is used.

SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := help
.DELETE_ON_ERROR:
MAKEFLAGS += --no-print-directory

# Interpreter that creates the virtualenv.
PYTHON ?= python3
# 1: also install the training stack (stable-baselines3 + torch, ~5 GB; rl-zoo3) into .venv.
# `make TRAIN=0 ...` skips it for a quick local setup.
TRAIN ?= 1
# 1: also install Ray (requirements/ray.txt, the extra hawkmoth-gym[ray]) for the tests
# marked `ray` and `hawkmoth grid|sweep --address`. `make RAY=0 ...` skips it.
RAY ?= 1
# 1: `make test` also runs the RLlib tests in their own venv .venv-rllib
# (requirements/rllib.txt: ray[rllib] pins gymnasium 1.2.2, the main venv 1.4.0).
# `make RLLIB=0 test` skips them.
RLLIB ?= 1

VENV := .venv
VPY := $(CURDIR)/$(VENV)/bin/python
VBIN := $(CURDIR)/$(VENV)/bin
WHEEL_DIR := target/wheels

# Cargo.lock is committed: never let a build rewrite it.
CARGO ?= cargo
CARGO_LOCKED := --locked

# pyo3's build script (clippy --features python, maturin) always sees the venv's interpreter.
export PYO3_PYTHON := $(VPY)
export PIP_DISABLE_PIP_VERSION_CHECK := 1
export PIP_NO_INPUT := 1

DEV_STAMP := $(VENV)/.stamp-dev
TRAIN_STAMP := $(VENV)/.stamp-train
ZOO_STAMP := $(VENV)/.stamp-zoo
RAY_STAMP := $(VENV)/.stamp-ray
VENV_STAMPS := $(DEV_STAMP) $(if $(filter 1,$(TRAIN)),$(TRAIN_STAMP) $(ZOO_STAMP)) \
               $(if $(filter 1,$(RAY)),$(RAY_STAMP))

.PHONY: help venv venv-rllib build develop test test-fast test-rust test-rust-debug test-python \
        test-python-fast test-min-deps test-rllib lint lint-fast fmt-check clippy ruff typecheck \
        layering stubtest fmt bench soak demo \
        train train-fast ship-policy train-flower ship-flower-policy cruise-eval train-cruise \
        ship-cruise-policy clean clean-venv

help: ## list the targets
	@grep -E '^[a-zA-Z_-]+:.*## ' $(MAKEFILE_LIST) | \
	  awk -F':.*## ' '{printf "  make %-12s %s\n", $$1, $$2}'

# --- virtualenv -----------------------------------------------------------------------

$(VENV)/pyvenv.cfg:
	$(PYTHON) -m venv $(VENV)

# The requirement files pin every package, transitive ones included: install them with
# --no-deps, then `pip check` fails if a pin is missing or inconsistent.
$(DEV_STAMP): $(VENV)/pyvenv.cfg requirements/pip.txt requirements/dev.txt
	$(VPY) -m pip install -q -r requirements/pip.txt
	$(VPY) -m pip install -q --no-deps -r requirements/dev.txt
	$(VPY) -m pip check
	touch $@

$(TRAIN_STAMP): $(DEV_STAMP) requirements/train.txt
	$(VPY) -m pip install -q --no-deps -r requirements/train.txt
	$(VPY) -m pip check
	touch $@

# rl-zoo3 on top of the training stack (tests/test_recipes.py, docs/ecosystem.md)
$(ZOO_STAMP): $(TRAIN_STAMP) requirements/zoo.txt
	$(VPY) -m pip install -q --no-deps -r requirements/zoo.txt
	$(VPY) -m pip check
	touch $@

# TorchRL and skrl on top of the training stack, reusing its torch (tests/test_recipes_torchrl.py,
# tests/test_recipes_skrl.py, docs/ecosystem.md); `make venv` installs them when TRAIN=1.
CLIENTS_STAMP := $(VENV)/.stamp-clients

$(CLIENTS_STAMP): $(TRAIN_STAMP) requirements/torchrl.txt requirements/skrl.txt
	$(VPY) -m pip install -q --no-deps -r requirements/torchrl.txt -r requirements/skrl.txt
	$(VPY) -m pip check
	touch $@

venv: $(if $(filter 1,$(TRAIN)),$(CLIENTS_STAMP))

# Pinned over dev + train (requirements/ray.txt says how it was resolved).
$(RAY_STAMP): $(DEV_STAMP) $(if $(filter 1,$(TRAIN)),$(TRAIN_STAMP)) requirements/ray.txt
	$(VPY) -m pip install -q --no-deps -r requirements/ray.txt
	$(VPY) -m pip check
	touch $@

venv: $(VENV_STAMPS) ## create .venv and install the pinned requirements (once per change)

# RLlib's own venv (`hawkmoth train --engine rllib`): requirements/rllib.txt, fully pinned.
RLLIB_VENV := .venv-rllib
RLLIB_PY := $(CURDIR)/$(RLLIB_VENV)/bin/python
RLLIB_STAMP := $(RLLIB_VENV)/.stamp-rllib

$(RLLIB_VENV)/pyvenv.cfg:
	$(PYTHON) -m venv $(RLLIB_VENV)

$(RLLIB_STAMP): $(RLLIB_VENV)/pyvenv.cfg requirements/pip.txt requirements/rllib.txt
	$(RLLIB_PY) -m pip install -q -r requirements/pip.txt
	$(RLLIB_PY) -m pip install -q --no-deps -r requirements/rllib.txt
	$(RLLIB_PY) -m pip check
	touch $@

venv-rllib: $(RLLIB_STAMP) ## create .venv-rllib (RLlib, gymnasium 1.2.2) from requirements/rllib.txt

# --- build ----------------------------------------------------------------------------

# The release wheel, built once per change of its sources: every target that needs it
# (test-python, stubtest, test-min-deps, test-rllib, demo) depends on this stamp, so one CI
# run (`make test`, then `make test-min-deps`) builds it once. `make build` always rebuilds.
WHEEL_SOURCES := Cargo.toml Cargo.lock pyproject.toml README.md \
  $(shell find rust hawkmoth_gym -type f -not -path '*/__pycache__/*' -not -name '*.so' 2>/dev/null)
WHEEL_STAMP := $(VENV)/.stamp-wheel

$(WHEEL_STAMP): $(VENV_STAMPS) $(WHEEL_SOURCES)
	rm -f $(WHEEL_DIR)/hawkmoth_gym-*.whl
	$(VBIN)/maturin build --release $(CARGO_LOCKED) --interpreter $(VPY) --out $(WHEEL_DIR)
	$(VPY) -m pip install -q --no-deps --force-reinstall $(WHEEL_DIR)/hawkmoth_gym-*.whl
	touch $@

build: venv ## build the release wheel and install it into .venv (what the tests import)
	rm -f $(WHEEL_STAMP)
	$(MAKE) $(WHEEL_STAMP)

develop: venv ## editable install into .venv (maturin develop --release) for quick iteration
	rm -f $(WHEEL_STAMP)  # .venv no longer holds the wheel: the next test target reinstalls it
	VIRTUAL_ENV=$(CURDIR)/$(VENV) $(VBIN)/maturin develop --release $(CARGO_LOCKED)

# --- tests and lints ------------------------------------------------------------------

test: lint test-rust test-python $(if $(filter 1,$(RLLIB)),test-rllib) ## every check CI runs: lints, cargo test, pytest (the whole suite)

# The everyday tier (a few minutes on a built tree): the lints without the stub check, the
# Rust unit and property tests, and the pytest tests not marked `full` (env conformance,
# the analyses' unit tests on short runs; tests/conftest.py says which files are `full`).
# It tests the installed package as it is: after changing Rust or Python, `make build`
# (or `make develop`) first.
test-fast: lint-fast test-rust test-python-fast ## the everyday tier: lints, Rust tests, pytest -m "not full"

# One build of the Rust tests, profile test-debug: release optimisation (the physics tests
# integrate many wingbeats, which unoptimised builds run tens of times slower), with debug
# assertions and overflow checks, no LTO. The unit, property and doc tests run once, with
# every check on; the LTO release build is the wheel's, which the Python tests exercise.
# No `--features python`: the Rust tests must link without libpython.
test-rust: ## cargo test (profile test-debug: optimised, debug assertions + overflow checks)
	$(CARGO) test --profile test-debug $(CARGO_LOCKED)

# (kept as a name: the unit tests alone, as test-rust runs them)
test-rust-debug:
	$(CARGO) test --profile test-debug $(CARGO_LOCKED) --lib

# Extra pytest arguments, e.g. `make test-python PYTEST_ARGS="-k smoke -x"`.
PYTEST_ARGS ?=

# pytest exits 5 when it collected no test: say so rather than fail with a bare code.
test-python: $(WHEEL_STAMP) ## pytest against the installed wheel (the whole suite)
	$(VBIN)/pytest $(PYTEST_ARGS) || { rc=$$?; \
	  if [ $$rc -eq 5 ]; then echo "error: pytest collected no tests" >&2; fi; exit $$rc; }

test-python-fast: venv ## pytest -m "not full" against the installed package (no rebuild)
	$(VBIN)/pytest -m "not full" $(PYTEST_ARGS) || { rc=$$?; \
	  if [ $$rc -eq 5 ]; then echo "error: pytest collected no tests" >&2; fi; exit $$rc; }

# The oldest dependencies pyproject.toml allows (requirements/min.txt: gymnasium 1.1,
# numpy 1.26, scipy 1.10, …) in a small extra venv without torch; the env tests run there on the wheel.
MIN_VENV := .venv-min
MIN_STAMP := $(MIN_VENV)/.stamp-min
MIN_TESTS := tests/test_env.py tests/test_vector.py tests/test_actions.py tests/test_reset_options.py \
             tests/test_adapter.py

$(MIN_STAMP): requirements/pip.txt requirements/min.txt
	rm -rf $(MIN_VENV)
	$(PYTHON) -m venv $(MIN_VENV)
	$(MIN_VENV)/bin/python -m pip install -q -r requirements/pip.txt
	$(MIN_VENV)/bin/python -m pip install -q --no-deps -r requirements/min.txt
	$(MIN_VENV)/bin/python -m pip check
	touch $@

test-min-deps: $(WHEEL_STAMP) $(MIN_STAMP) ## the env tests against the minimum dependencies (.venv-min)
	$(MIN_VENV)/bin/python -m pip install -q --no-deps --force-reinstall $(WHEEL_DIR)/hawkmoth_gym-*.whl
	$(MIN_VENV)/bin/python -c 'import gymnasium, numpy, matplotlib, tqdm; \
	  print("gymnasium", gymnasium.__version__, "numpy", numpy.__version__, \
	        "matplotlib", matplotlib.__version__, "tqdm", tqdm.__version__)'
	$(MIN_VENV)/bin/pytest -p no:cacheprovider $(MIN_TESTS)

# The RLlib engine's tests in .venv-rllib, against the wheel `make build` made (abi3).
test-rllib: $(WHEEL_STAMP) venv-rllib ## the RLlib tests (tests/test_ray_rllib.py) in .venv-rllib
	$(RLLIB_PY) -m pip install -q --no-deps --force-reinstall $(WHEEL_DIR)/hawkmoth_gym-*.whl
	$(RLLIB_PY) -m pip check
	$(RLLIB_VENV)/bin/pytest -q tests/test_ray_rllib.py

lint: lint-fast stubtest ## formatting, clippy (with and without python), ruff, mypy, layering, stubtest

lint-fast: fmt-check clippy ruff typecheck layering ## the lints that need no build (all but stubtest)

fmt-check: venv
	$(CARGO) fmt --all --check
	$(VBIN)/ruff format --check .

clippy: venv
	$(CARGO) clippy $(CARGO_LOCKED) --all-targets -- -D warnings
	$(CARGO) clippy $(CARGO_LOCKED) --all-targets --features python -- -D warnings

ruff: venv
	$(VBIN)/ruff check .

# mypy over the package and tests/typing/ (settings in pyproject.toml); reads _core.pyi, so
# no build is needed.
typecheck: venv
	$(VBIN)/mypy

# The layering contract of the package ([tool.importlinter] in pyproject.toml), read from
# the sources (PYTHONPATH: this tree, not the installed wheel).
layering: venv
	PYTHONPATH=$(CURDIR) $(VBIN)/lint-imports --no-cache

# The stub against the built extension (mypy's stubtest, which imports it): says what to add.
stubtest: $(WHEEL_STAMP)
	cd $(VENV) && $(VPY) $(CURDIR)/tests/typing/check_stub.py

fmt: venv ## format Rust and Python sources in place, apply ruff's safe fixes
	$(CARGO) fmt --all
	$(VBIN)/ruff check --fix .
	$(VBIN)/ruff format .

bench: ## criterion benchmarks (cargo bench)
	$(CARGO) bench $(CARGO_LOCKED)

# Soak (not part of `make test`): the vector env at severe gusts with random actions for
# SOAK_MINUTES, RSS sampled every SOAK_INTERVAL s; fails on a non-finite value or memory
# growth. `make soak SOAK_MINUTES=10 SOAK_ENVS=256`.
SOAK_MINUTES ?= 2
SOAK_ENVS ?= 64
SOAK_INTERVAL ?= 10
soak: $(WHEEL_STAMP) ## soak benchmark: RSS over time and non-finite values (results/soak.json)
	mkdir -p results
	$(VPY) benches/soak.py --minutes $(SOAK_MINUTES) --envs $(SOAK_ENVS) \
	  --interval $(SOAK_INTERVAL) --json results/soak.json

# The report runs every analysis and compares open loop, LQR and the shipped PPO policy
# (hawkmoth_gym/data/policies/ppo_hover, package data); it reads results/bench.json and links the
# untrimmed first flight, so those two run first.
demo: $(WHEEL_STAMP) ## build, then benchmarks, every analysis and the controllers: results/REPORT.md
	mkdir -p results
	$(VBIN)/hawkmoth --version
	$(VBIN)/hawkmoth bench --json results/bench.json
	$(VPY) examples/first_flight.py
	$(VBIN)/hawkmoth report --out results

# Training: `make train` reproduces the shipped policy into $(TRAIN_OUT) (seed and config in
# hawkmoth_gym/data/configs/default.toml); `make ship-policy` copies its best model into
# hawkmoth_gym/data/policies/ppo_hover (package data: the next `make build` ships it).
TRAIN_CONFIG ?= hawkmoth_gym/data/configs/default.toml
TRAIN_OUT ?= results/train/default
POLICY_DIR := hawkmoth_gym/data/policies/ppo_hover

train: $(WHEEL_STAMP) ## train the PPO hover policy (default config, ~12 min here) into results/train/
	$(VBIN)/hawkmoth train --config $(TRAIN_CONFIG) --out $(TRAIN_OUT)

ship-policy: ## copy the trained best model + normalisation + meta into the package data
	mkdir -p $(POLICY_DIR)
	cp $(TRAIN_OUT)/best/model.zip $(POLICY_DIR)/model.zip
	cp $(TRAIN_OUT)/best/vecnormalize.pkl $(POLICY_DIR)/vecnormalize.pkl
	cp $(TRAIN_OUT)/meta.json $(POLICY_DIR)/meta.json

# The fast recipe (hawkmoth_gym/data/configs/fast.toml): PPO until the competence criterion
# is met on the report's 86 scenarios (then it stops), with the learning curve beside the
# model; docs/training.md has its times to competence and the table of tries.
# `make train-fast SEED=1` trains another seed into results/train/fast_seed1.
SEED ?= 0
FAST_OUT ?= results/train/fast_seed$(SEED)

train-fast: $(WHEEL_STAMP) ## train the fast recipe until competent into results/train/fast_seed$(SEED)
	$(VBIN)/hawkmoth train --config hawkmoth_gym/data/configs/fast.toml --seed $(SEED) --out $(FAST_OUT)

# The flower tracker (hawkmoth_gym/data/configs/flower.toml, task = "flower"), shipped as
# hawkmoth_gym/data/policies/ppo_flower (its README has the time and the evaluation).
FLOWER_OUT ?= results/train/flower

train-flower: $(WHEEL_STAMP) ## train the PPO flower tracker (flower config, ~20 min here) into results/train/flower
	$(VBIN)/hawkmoth train --config hawkmoth_gym/data/configs/flower.toml --out $(FLOWER_OUT)

ship-flower-policy: ## copy the trained flower tracker into hawkmoth_gym/data/policies/ppo_flower
	$(MAKE) ship-policy TRAIN_OUT=$(FLOWER_OUT) POLICY_DIR=hawkmoth_gym/data/policies/ppo_flower

# The cruise task (docs/forward.md): evaluate the open loop, the gain-scheduled LQRs and the
# shipped policy hawkmoth_gym/data/policies/ppo_cruise on the seeded scenarios (32 per gust
# level; ~10 s here): table, JSON and figure.
CRUISE_OUT ?= results/cruise

cruise-eval: $(WHEEL_STAMP) ## cruise task: baselines and the shipped PPO policy, table, JSON and figure into results/cruise
	$(VBIN)/hawkmoth evaluate --task cruise --controller all --json $(CRUISE_OUT)/cruise_eval.json --plot $(CRUISE_OUT)

# The cruise policy's recipe (training/cruise.toml: fixed env steps, one torch thread, so
# it trains the shipped policy bit for bit; compare meta.json's parameters_sha256), then
# its evaluation against the baselines into $(CRUISE_TRAIN_OUT)/eval. (Run from the venv's
# directory: `python -m` puts the working directory first on the path, and the source
# tree's hawkmoth_gym has no compiled core.)
CRUISE_RECIPE ?= training/cruise.toml
CRUISE_TRAIN_OUT ?= results/train/cruise

train-cruise: $(WHEEL_STAMP) ## train the cruise PPO recipe (training/cruise.toml) into results/train/cruise and evaluate it
	cd $(VENV) && $(VPY) -m hawkmoth_gym.cruise_eval --recipe $(abspath $(CRUISE_RECIPE)) \
	  --train-out $(abspath $(CRUISE_TRAIN_OUT)) --out $(abspath $(CRUISE_TRAIN_OUT))/eval

ship-cruise-policy: ## copy the trained cruise policy and its record into hawkmoth_gym/data/policies/ppo_cruise
	cp $(CRUISE_TRAIN_OUT)/model.zip $(CRUISE_TRAIN_OUT)/meta.json hawkmoth_gym/data/policies/ppo_cruise/

# --- cleaning -------------------------------------------------------------------------

clean: ## remove build outputs and caches (keeps .venv)
	$(CARGO) clean
	rm -f $(WHEEL_STAMP)
	rm -rf dist build .pytest_cache .ruff_cache
	rm -f hawkmoth_gym/_core*.so
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -print0 | xargs -0 rm -rf

clean-venv: ## remove .venv, .venv-min and .venv-rllib (the next target that needs one rebuilds it)
	rm -rf $(VENV) $(MIN_VENV) $(RLLIB_VENV)
