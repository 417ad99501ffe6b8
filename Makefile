# Two commands for a fresh machine: `make demo` (set-up + the embedded default job) and
# `make test` (set-up + the test suite CI runs). Both are idempotent and create .venv.
SHELL := /bin/bash
PY := .venv/bin/python
export OMP_NUM_THREADS := 1
export MKL_NUM_THREADS := 1
export PYTHONUNBUFFERED := 1
export RAY_USAGE_STATS_ENABLED := 0
# The venv's tools (ray, python) first, as an activated venv would have them.
export PATH := $(CURDIR)/.venv/bin:$(PATH)

.PHONY: setup demo test test-slow lint bench

setup:
	bash scripts/setup.sh

# The embedded default: Algorithm 1 on the Figure 2 toy job, local Ray with 2 CPUs (~1 min).
demo: setup
	$(PY) -m ctxtree validate jobs/demo-toy.yaml
	rm -rf runs/demo-toy
	$(PY) -m ctxtree run jobs/demo-toy.yaml --run-dir runs/demo-toy

lint: setup
	.venv/bin/ruff check service tests bench
	.venv/bin/ruff format --check service tests bench

test: setup lint
	$(PY) -m pytest -m "not slow" -q -p no:warnings

test-slow: setup
	$(PY) -m pytest -m slow -q -p no:warnings

bench: setup
	$(PY) bench/envs.py
	$(PY) bench/train_throughput.py --iterations 4 --repeats 5
	$(PY) bench/fanout.py
	$(PY) bench/tree_scale.py
	$(PY) bench/serve.py
