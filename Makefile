# Two commands for a fresh machine: `make demo` (set-up + the embedded default job) and
# `make test` (set-up + the test suite CI runs). Both are idempotent and create .venv.
SHELL := /bin/bash
PY := .venv/bin/python
export OMP_NUM_THREADS := 1
export MKL_NUM_THREADS := 1
export PYTHONUNBUFFERED := 1
export RAY_USAGE_STATS_ENABLED := 0

.PHONY: setup demo test test-slow lint bench

setup:
	bash scripts/setup.sh

demo: setup
	$(PY) -m ctxtree validate jobs/demo-toy.yaml
	$(PY) -m ctxtree contexts jobs/demo-toy.yaml --out runs/demo-toy/contexts.parquet
	rm -rf runs/demo-toy/policy
	$(PY) -m ctxtree train jobs/demo-toy.yaml --out runs/demo-toy/policy

lint: setup
	.venv/bin/ruff check service tests bench
	.venv/bin/ruff format --check service tests bench

test: setup lint
	$(PY) -m pytest -m "not slow" -q

test-slow: setup
	$(PY) -m pytest -m slow -q

bench: setup
	$(PY) bench/envs.py
