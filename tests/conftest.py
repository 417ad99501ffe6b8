"""Shared fixtures: jobs built in memory, and the repository's job files."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")

ROOT = Path(__file__).resolve().parents[1]
JOBS = ROOT / "jobs"
ALL_METHODS = [
    *("algo1", "base", "base-f1", "direct", "direct-f1", "oracle", "oracle-f1"),
    *("base_fair", "base_fair-f1"),
]
"""Every method a comparison with true groups reports by default, in table order."""


REFUSAL_TIMES: list[tuple[str, float]] = []
"""(case, seconds) of every refusal the suite timed; summarised at the end of the run."""


def pytest_terminal_summary(terminalreporter) -> None:
    """The suite's timing report of refusals (measured, not asserted: CI machines vary)."""
    if REFUSAL_TIMES:
        case, worst = max(REFUSAL_TIMES, key=lambda t: t[1])
        terminalreporter.write_line(
            f"refusals: {len(REFUSAL_TIMES)} timed, slowest {worst:.3f} s ({case}), "
            f"median {sorted(t for _, t in REFUSAL_TIMES)[len(REFUSAL_TIMES) // 2]:.3f} s"
        )


def ctxtree_process(*args: str, extra_env: dict[str, str] | None = None) -> subprocess.Popen:
    """The real ``ctxtree`` CLI in its own process group (so a test can kill all of it)."""
    env = {
        **os.environ,
        "OMP_NUM_THREADS": "1",
        "RAY_USAGE_STATS_ENABLED": "0",
        **(extra_env or {}),
    }
    return subprocess.Popen(
        [sys.executable, "-m", "ctxtree", *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def feature(name: str, kind: str = "effective", n: int = 10, **law: Any) -> dict[str, Any]:
    """A feature dict with one range covering ids 0..n-1 (constant 1.0 unless told)."""
    law = law or {"dist": "constant", "value": 1.0}
    return {"name": name, "kind": kind, "ranges": [{"ids": [0, n - 1], **law}]}


def job_dict(family: str = "pendulum", n: int = 10, features: list | None = None, **extra: Any):
    """A minimal valid job document for ``family``."""
    data: dict[str, Any] = {
        "name": "t",
        "env": {"family": family},
        "contexts": {"n": n, "seed": 0, "features": features or [feature("g", n=n)]},
    }
    data["contexts"].update(extra)
    return data


@pytest.fixture
def jobs_dir() -> Path:
    return JOBS


@pytest.fixture(scope="session")
def ray_local():
    """A plain local Ray with 2 CPUs for the whole session (what `ctxtree` starts by default)."""
    import ray

    from ctxtree.ray_session import start_ray

    start_ray()
    yield ray
    ray.shutdown()
