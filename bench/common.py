"""Shared helpers for benchmarks: the command line's ``--smoke`` and the result record's file."""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

from ctxtree.provenance import cpu_model

RESULTS = Path(__file__).resolve().parent / "results"
RESULTS_ENV = "BENCH_RESULTS_DIR"
"""Where records go instead of bench/results/ (the smoke test sets it)."""


def min_median(samples: list[float]) -> dict[str, float]:
    """The repeats of one measurement as ``{"min", "median"}`` (rounded to 0.1)."""
    return {"min": round(min(samples), 1), "median": round(statistics.median(samples), 1)}


def bench_parser(doc: str | None) -> argparse.ArgumentParser:
    """The bench's argument parser, with ``--smoke``: tiny budgets, seconds, so that a bench
    which no longer runs against the code fails ``make test``; its record never goes to
    bench/results/."""
    parser = argparse.ArgumentParser(description=(doc or "").splitlines()[0])
    parser.add_argument(
        "--smoke", action="store_true", help="tiny budgets; the record goes to a temp dir"
    )
    return parser


def results_dir(*, smoke: bool) -> Path:
    """$BENCH_RESULTS_DIR when set, else a temp dir for a smoke run, else bench/results/."""
    if os.environ.get(RESULTS_ENV):
        return Path(os.environ[RESULTS_ENV])
    if smoke:
        return Path(tempfile.gettempdir()) / "ctxtree-bench-smoke"
    return RESULTS


def write_result(
    *,
    name: str,
    metric: str,
    value: float | None,
    unit: str,
    target: str | None,
    passed: bool | None,
    details: dict[str, Any],
    smoke: bool = False,
) -> Path:
    """Write ``<name>.json`` in the project's benchmark record format.

    Args:
        target: None for a bench that records a measurement without a target.
        passed: whether ``value`` meets ``target``; None where there is no target.
        smoke: a ``--smoke`` run (its record says so and goes to :func:`results_dir`).
    """
    if (target is None) != (passed is None):
        raise ValueError(f"{name}: a target needs a pass verdict and only a target has one")
    out = results_dir(smoke=smoke)
    out.mkdir(parents=True, exist_ok=True)
    record = {
        "name": name,
        "metric": metric,
        "value": value,
        "unit": unit,
        "target": target,
        "pass": passed if passed is None else bool(passed),
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "details": {
            "machine": f"{cpu_model()} ({platform.machine()}), {os.cpu_count()} CPUs",
            "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
            # runnable processes over the last 1, 5 and 15 minutes: above the CPU count, the
            # bench shared the machine with other work
            "load_average": [round(x, 2) for x in os.getloadavg()],
            **({"smoke": True} if smoke else {}),
            **details,
        },
    }
    path = out / f"{name}.json"
    path.write_text(json.dumps(record, indent=2) + "\n")
    return path
