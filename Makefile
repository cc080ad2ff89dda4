# One-command set-up: `make demo` runs the demo, `make test` runs lint + tests.
# Each target creates .venv if absent and installs the CPU build of torch first (from
# PyTorch's CPU wheel index, TORCH_INDEX; where that index does not answer within
# TORCH_TIMEOUT seconds, from the package index pip is configured with, which may hold
# only CUDA builds), so no multi-GB CUDA build is pulled in where the CPU index is
# reachable. `make demo` installs what the demo needs (the train extra); `make test` adds
# the dev and docs extras (the libraries the tests drive: Ray, TorchRL, skrl, ...).
SHELL  := /bin/bash
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
TORCH  ?= 2.13.0
TORCH_INDEX   ?= https://download.pytorch.org/whl/cpu
TORCH_TIMEOUT ?= 15
BASE   := $(VENV)/.installed-base
STAMP  := $(VENV)/.installed
DEMO_OUT ?= runs/demo

SEEDS  ?= 0 1 2 3 4
SCRATCH_SEEDS ?= 0 1 2

.PHONY: venv demo test check docs lint bench models results clean

venv: $(STAMP)

# the venv, torch's CPU build and the package with what the demo needs
$(BASE): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	$(PY) -m pip install --timeout $(TORCH_TIMEOUT) --retries 0 --index-url $(TORCH_INDEX) \
	    "torch==$(TORCH)" || $(PY) -m pip install "torch==$(TORCH)"
	$(PY) -m pip install -e ".[train]"
	$(PY) -m tendon_gym.core.compile
	touch $(BASE)

# everything the tests and the docs need besides
$(STAMP): $(BASE)
	$(PY) -m pip install -e ".[train,dev,docs]"
	touch $(STAMP)

demo: $(BASE)
	$(PY) demo.py --out $(DEMO_OUT)

lint: $(STAMP)
	$(PY) -m ruff check .

# The fast tier, for each try of a change: ruff and the tests of the physics and the
# declarations (pytest -m fast; docs/architecture.md).
check: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m pytest -q -m fast -n 2

test: $(STAMP)
	$(PY) -m ruff check .
	NO_MKDOCS_2_WARNING=1 $(PY) -m mkdocs build --strict --quiet
	$(PY) -m pytest -q -n auto --dist worksteal

docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(PY) -m mkdocs build --strict

# Retrain the shipped models (one run at a time: a recipe's update takes both cores; see
# docs/experiments.md for the time this takes), then copy each run's best model to
# agents/models/NAME_sSEED (model, normalisation, run.json, learning curve). SHIPPED: the
# residual families, on SEEDS; SCRATCH: the families from scratch (the plain-RL rows), on
# SCRATCH_SEEDS.
# RAY=local (a Ray started here), RAY=auto or RAY=ADDRESS (a cluster): every training as
# a Ray task (tendon_gym.agents.scaleout), and make results' comparisons too.
SHIPPED ?= ppo_residual sac_residual
SCRATCH ?= ppo sac
RAY    ?=
models: $(STAMP)
ifneq ($(RAY),)
	$(PY) -m tendon_gym.agents.scaleout --address $(RAY) $(foreach r,$(SHIPPED),--recipe $(r)) \
	  $(foreach s,$(SEEDS),--seed $(s)) --out runs/models --overwrite --no-progress
	$(PY) -m tendon_gym.agents.scaleout --address $(RAY) $(foreach r,$(SCRATCH),--recipe $(r)) \
	  $(foreach s,$(SCRATCH_SEEDS),--seed $(s)) --out runs/models --overwrite --no-progress
else
	for rs in $(foreach r,$(SHIPPED),$(foreach s,$(SEEDS),$(r):$(s))) \
	          $(foreach r,$(SCRATCH),$(foreach s,$(SCRATCH_SEEDS),$(r):$(s))); do \
	  r=$${rs%:*}; s=$${rs#*:}; \
	  $(PY) train.py --config $$r --seed $$s --out runs/models/$${r}_s$$s --no-progress \
	    --overwrite || exit 1; \
	done
endif
	for rs in $(foreach r,$(SHIPPED),$(foreach s,$(SEEDS),$(r):$(s))) \
	          $(foreach r,$(SCRATCH),$(foreach s,$(SCRATCH_SEEDS),$(r):$(s))); do \
	  r=$${rs%:*}; s=$${rs#*:}; \
	  $(PY) -m tendon_gym.agents.learning.ship runs/models/$${r}_s$$s agents/models/$${r}_s$$s; \
	done

# The README's results: every shipped model, the paper's controller in both forms and
# sensings, the LQR, the privileged lqr-true and MPC (the bound: its first 10 seeds per task)
# on held-out seeds of the v2 tasks, then every task in 4 s episodes (TendonArm-v2's
# length); evaluate.py also draws the models' learning curves.
results: $(STAMP)
	$(PY) evaluate.py $(foreach m,$(wildcard agents/models/*_s[0-9]*),--policy $(m)) \
	  --policy baseline-colocated --policy baseline-noncolocated \
	  --policy baseline-tracking-colocated --policy baseline-tracking-noncolocated \
	  --policy zero --policy lqr --policy lqr-true --policy mpc --mpc-episodes 10 \
	  --task moves --task step --task sine --task chirp --out docs/results --overwrite \
	  --no-progress $(if $(RAY),--ray $(RAY))
	$(PY) evaluate.py $(foreach m,$(wildcard agents/models/*_s[0-9]*),--policy $(m)) \
	  --policy baseline-colocated --policy baseline-tracking-colocated \
	  --policy baseline-tracking-noncolocated --policy lqr \
	  --task moves --task step --task sine --task chirp --seconds 4 --out docs/results-4s \
	  --overwrite --no-progress $(if $(RAY),--ray $(RAY))
	$(PY) -m tendon_gym.doc_tables --block results docs/results/results.md docs/results.md
	$(PY) -m tendon_gym.doc_tables --block results-targets docs/results/targets.md docs/results.md
	$(PY) -m tendon_gym.doc_tables --block results-4s docs/results-4s/targets.md docs/results.md

bench: $(STAMP)
	$(PY) benchmarks/bench_speed.py

clean:
	rm -rf $(VENV) build site *.egg-info .pytest_cache
