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

.PHONY: setup browser demo reproduce test test-slow lint bench

setup:
	bash scripts/setup.sh

# Debian's chromium for the report's browser test (installed when missing, as root).
browser:
	bash scripts/setup_browser.sh

# The embedded default: the full comparison (Algorithm 1, pi_base, pi_direct-cluster, the
# oracle, the fair-budget base) on the Figure 2 toy job, local Ray with 2 CPUs (~2 min),
# then its report (runs/toy-comparison/report/index.html).
demo: setup
	$(PY) -m ctxtree validate jobs/toy-comparison.yaml
	rm -rf runs/toy-comparison
	$(PY) -m ctxtree run jobs/toy-comparison.yaml --run-dir runs/toy-comparison
	$(PY) -m ctxtree report runs/toy-comparison

# The seven results of docs/results/ at converged budgets (pilots, 5 seeds, both critics;
# several hours on 2 CPUs, resumable: rerun to continue).
reproduce: setup
	bash scripts/reproduce.sh

lint: setup
	.venv/bin/ruff check service tests bench scripts
	.venv/bin/ruff format --check service tests bench scripts
	.venv/bin/mypy

test: setup browser lint
	$(PY) -m pytest -m "not slow" -q -p no:warnings

test-slow: setup
	$(PY) -m pytest -m slow -q -p no:warnings

bench: setup
	$(PY) bench/peer_sb3.py
	$(PY) bench/envs.py
	$(PY) bench/acting.py
	$(PY) bench/array_rollouts.py
	$(PY) bench/in_process.py
	$(PY) bench/fused_adam.py
	$(PY) bench/train_throughput.py --iterations 4 --repeats 5
	$(PY) bench/fanout.py
	$(PY) bench/tree_scale.py
	$(PY) bench/tree_wall.py --cluster
	$(PY) bench/serve.py
	$(PY) bench/experiment_time.py
	$(PY) bench/readme_table.py
