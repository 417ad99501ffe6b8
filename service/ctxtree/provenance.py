"""What a run trains with and where it ran: the resolved settings and the environment.

A job as written leaves most hyperparameters to ctxtree's defaults (``null`` in the job); the
values used come from :mod:`ctxtree.config.defaults` at run time. A run directory records
them resolved, per algorithm the job trains, with the model and env settings
(:func:`resolved_settings`, stored in ``job.json``, whose ``config_hash`` covers them: a
resume whose resolved values differ is refused naming the first one, :func:`first_difference`)
and the environment it ran in (:func:`environment`, ``provenance.json``: package versions, the
code's commit, Python, OS, CPUs and thread settings).
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import subprocess
import sys
from dataclasses import asdict
from importlib import metadata
from pathlib import Path
from typing import Any

from ctxtree.config import JobConfig
from ctxtree.families import family_spec

PACKAGES = (
    "ctxtree",
    "ray",
    "torch",
    "gymnasium",
    "carl-bench",
    "or-gym",
    "scikit-learn",
    "numpy",
    "pyarrow",
    "pydantic",
)
THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
TRACKING_HASHED: dict[str, Any] = {"training": {"resources"}}
"""What the hash left out before 2026-12-25: runs started with a ``tracking`` section then
hold a hash of it, and still resume with the same section (:func:`accepted_hashes`)."""
NOT_HASHED: dict[str, Any] = {**TRACKING_HASHED, "tracking": True}
"""Job fields that say where a run trains or logs, not what it trains: a run resumes with
other values (on a bigger machine, or logging elsewhere)."""


def algorithms_of(job: JobConfig) -> list[str]:
    """Every algorithm the job trains: the experiment's, else ``training.algorithm``."""
    if job.experiment is not None and job.experiment.algorithms:
        return list(job.experiment.algorithms)
    return [job.training.algorithm]


def resolved_settings(job: JobConfig) -> dict[str, Any]:
    """The settings every policy of ``job`` trains with, defaults filled in (JSON-ready)."""
    from ctxtree.config.defaults import resolve_hyperparameters

    family = job.env.family
    hyper = {
        algo: asdict(
            resolve_hyperparameters(job.training.model_copy(update={"algorithm": algo}), family)
        )
        for algo in algorithms_of(job)
    }
    return {
        "hyperparameters": hyper,
        "model": job.training.model.model_dump(mode="json"),
        "env": {
            "family": family,
            "max_episode_steps": job.env.max_episode_steps,
            "obs_scale": family_spec(family).obs_scale_list(),
        },
    }


def resolved_lines(resolved: dict) -> list[str]:
    """One line per algorithm's resolved hyperparameters, and one for the model."""
    lines = []
    for algo, values in resolved["hyperparameters"].items():
        text = ", ".join(
            f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}" for k, v in values.items()
        )
        lines.append(f"resolved   {algo}: {text}")
    model = resolved["model"]
    lines.append(f"model      {', '.join(f'{k} {v}' for k, v in model.items())}")
    return lines


def settings_hash(job: JobConfig, *, exclude: dict[str, Any] = NOT_HASHED) -> str:
    """The hash a run directory binds to: the job as written (but ``exclude``) and its
    resolved settings."""
    written = job.model_dump(mode="json", exclude_none=True, exclude=exclude)
    blob = json.dumps({"job": written, "resolved": resolved_settings(job)}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def accepted_hashes(job: JobConfig) -> set[str]:
    """The config hashes a run of ``job`` may hold: today's, and the one that also covered
    the ``tracking`` section (runs started before it left the hash)."""
    return {settings_hash(job), settings_hash(job, exclude=TRACKING_HASHED)}


def first_difference(stored: Any, current: Any, path: str = "") -> str | None:
    """The first path (``a.b.c``) where two JSON values differ, with both values."""
    if isinstance(stored, dict) and isinstance(current, dict):
        for key in sorted(set(stored) | set(current)):
            sub = f"{path}.{key}" if path else str(key)
            if key not in stored or key not in current:
                return f"{sub}: stored {stored.get(key)!r}, now {current.get(key)!r}"
            found = first_difference(stored[key], current[key], sub)
            if found:
                return found
        return None
    if stored != current:
        return f"{path}: stored {stored!r}, now {current!r}"
    return None


def code_commit() -> str:
    """The git commit of ctxtree's source tree ("+dirty" with local changes), or "unknown"."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{head}+dirty" if dirty else head


def cpu_model() -> str:
    """The CPU's model name (Linux's /proc/cpuinfo, else the platform's processor string).

    Recorded because float results differ across CPU models: a seed trains the same policy
    every time on one machine, but not the same one on an Intel and on an AMD machine.
    """
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def environment() -> dict[str, Any]:
    """Where a run ran: packages, code commit, Python, OS, CPU model and count, threads."""
    versions: dict[str, str | None] = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {
        "packages": versions,
        "commit": code_commit(),
        "python": sys.version.split()[0],
        "os": platform.platform(),
        "machine": platform.machine(),
        "cpu_model": cpu_model(),
        "cpu_count": os.cpu_count(),
        "threads": {name: os.environ.get(name) for name in THREAD_VARIABLES},
    }
