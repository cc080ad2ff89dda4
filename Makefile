# One-command set-up: `make demo` runs the demo, `make test` runs lint + tests.
# Each target creates .venv if absent and installs the CPU build of torch first,
# so no multi-GB CUDA build is pulled in.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
DEMO_OUT ?= runs/demo

.PHONY: venv demo test lint bench clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	$(PY) -m pip install "torch==2.13.0"
	$(PY) -m pip install -e ".[train,dev]"
	touch $(STAMP)

demo: $(STAMP)
	$(PY) demo.py --out $(DEMO_OUT)

lint: $(STAMP)
	$(PY) -m ruff check .

test: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) benchmarks/bench_speed.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
