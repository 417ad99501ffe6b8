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
python -m pip install -q --upgrade pip
# 1. torch first, pinned: 2.13.0 is the CPU wheel on this disk; anything else downloads CUDA.
python -m pip install -q torch==2.13.0
# 2. carl-bench and or-gym without their (wrong) dependency pins; their real runtime needs are
#    listed in pyproject.toml and installed in step 3.
python -m pip install -q --no-deps carl-bench==1.1.1 or-gym==0.5.0
# 3. ctxtree itself (editable), with the dev tools.
python -m pip install -q -e ".[dev]"
echo "$HASH" > "$STAMP"
