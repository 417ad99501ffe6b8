"""Shared helpers for benchmarks: the result record and its JSON file."""

from __future__ import annotations

import datetime as dt
import json
import os
import platform
import sys
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().parent / "results"


def write_result(
    *,
    name: str,
    metric: str,
    value: float,
    unit: str,
    target: str,
    passed: bool,
    details: dict[str, Any],
) -> Path:
    """Write ``bench/results/<name>.json`` in the project's benchmark record format."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    record = {
        "name": name,
        "metric": metric,
        "value": value,
        "unit": unit,
        "target": target,
        "pass": bool(passed),
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "details": {
            "machine": f"{platform.machine()}, {os.cpu_count()} CPUs",
            "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
            **details,
        },
    }
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps(record, indent=2) + "\n")
    return path
