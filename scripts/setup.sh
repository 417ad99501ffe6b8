#!/usr/bin/env bash
# Idempotent set-up: creates .venv when missing and installs ctxtree with everything it needs.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null || PY=python3
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
. .venv/bin/activate
STAMP=.venv/.ctxtree-setup
HASH=$(cat pyproject.toml scripts/setup.sh | sha256sum | cut -d' ' -f1)
if [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$HASH" ]; then
  exit 0
fi
# -qq: pip's errors only. Its warnings here are about this machine's pip configuration (find-links
# folders that do not exist), not about ctxtree; a real problem still fails the install.
PIP="python -m pip install -qq"
$PIP --upgrade pip
# 1. torch first, pinned: 2.13.0 is the CPU wheel on this disk; anything else downloads CUDA.
$PIP torch==2.13.0
# 2. ctxtree itself (editable), with the dev tools and the benchmarks' peer (make test runs
#    every bench's smoke mode, Stable-Baselines3's included).
$PIP -e ".[dev,bench]"
# 3. carl-bench and or-gym without their (wrong) dependency pins, last: their real runtime
#    needs are in pyproject.toml (step 2), and an install after them would print pip's
#    "ERROR: pip's dependency resolver ..." block for their pins (gymnasium<1.0) every time.
$PIP --no-deps carl-bench==1.1.1 or-gym==0.5.0
echo "$HASH" > "$STAMP"
