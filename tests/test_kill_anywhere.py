"""Kill it anywhere: a small full comparison (a tree, every baseline, both protocols)
SIGKILLed at many points of its run by a seeded schedule, resumed after each.

After every kill every stored file reads; every resume completes; no node finished before
a kill is trained again (its stored trial start is unchanged); a finished cell's tables are
not rewritten; and the final tables have what an uninterrupted run of the same job has:
the same methods and episodes, and the same returns for every method whose policies trained
without being interrupted (training is seeded end to end, so such a policy is the
reference's own; one resumed from a mid-trial checkpoint is not). Two sizes, both in
``make test-slow`` (about 9 min for the short one on a slow 2-CPU machine): the short one (at
least 8 kill points, one seed, depth 1) and the long one (at least 20, two seeds, depth 2).
``make test`` keeps tests/test_driver.py's kills at chosen points.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
import yaml

from ctxtree.run_dir import KILL_AFTER_WRITE_ENV

from conftest import JOBS, ctxtree_process

STORE_WRITES = ["nodes.parquet", "embeddings.parquet", "episodes.parquet", "methods.parquet"]


def _job(tmp_path: Path, *, seeds: list[int], depth: int) -> Path:
    data = yaml.safe_load((JOBS / "toy-comparison.yaml").read_text())
    data["training"]["env_steps"] = 3000
    data["tree"] = {"max_depth": depth, "prune": True}
    data["experiment"] = {"seeds": seeds, "episodes": 40, "n_mc": 10}
    path = tmp_path / "job.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _start(*args: str, env: dict[str, str] | None = None) -> subprocess.Popen:
    return ctxtree_process(*args, extra_env=env)


def _phase(stderr: str) -> str:
    """Where the driver was, from its last progress line."""
    lines = [x for x in stderr.splitlines() if x.startswith("[ctxtree")]
    last = lines[-1] if lines else ""
    for pattern, phase in [
        (r"node 0: (training|\d+ env)", "root"),
        (r"node 0\.\S+: (training|\d+ env)", "inner nodes"),
        (r"node \S+: (split|leaf)", "embed/cluster/store"),
        (r"training \d+ polic|node (base|direct|oracle)\S*: (training|\d+)", "baselines"),
        (r"evaluating", "evaluation"),
        (r"cell \d/\d", "between cells"),
        (r"starting|resuming", "start"),
    ]:
        if re.search(pattern, last):
            return phase
    return "start" if not last else "other"


def _stored_files_read(run_dir: Path) -> None:
    for path in run_dir.rglob("*.parquet"):
        if "tune" not in path.parts and not path.name.startswith("."):
            pq.read_table(path)
    for path in run_dir.rglob("job.json"):
        json.loads(path.read_text())


def _finished_nodes(run_dir: Path) -> dict[str, float]:
    """(tree path, node id) -> trial start of every node stored as done or pruned."""
    out = {}
    for nodes in run_dir.rglob("nodes.parquet"):
        if "tune" in nodes.parts:
            continue
        df = pd.read_parquet(nodes)
        for _, row in df[df["status"].isin(["done", "pruned"])].iterrows():
            out[f"{nodes.parent.relative_to(run_dir)}/{row['node_id']}"] = row["trial_start"]
    return out


def _cell_tables(run_dir: Path) -> dict[str, int]:
    return (
        {
            str(p.relative_to(run_dir)): p.stat().st_mtime_ns
            for p in (run_dir / "cells").rglob("methods.parquet")
        }
        if (run_dir / "cells").exists()
        else {}
    )


class _Schedule:
    """The seeded kill schedule, shared by the cycles: kill k's time or store write."""

    def __init__(self, ref_wall: float, *, every: int = 6, kills: int = 24) -> None:
        self.rng = np.random.default_rng(2026)
        self.k = 0
        self.every = every
        self.latest_s = max(10.0, ref_wall / (kills / 2.4))

    def kill_once(self, job: Path, run_dir: Path) -> tuple[int, str, str]:
        """One run killed at the schedule's next point: (return code, where, stderr)."""
        k, self.k = self.k, self.k + 1
        if k % self.every == self.every - 1:  # right after one of the store's writes
            point = STORE_WRITES[(k // self.every) % len(STORE_WRITES)]
            env = {KILL_AFTER_WRITE_ENV: point}
            proc = _start("run", str(job), "--run-dir", str(run_dir), env=env)
            _, err = proc.communicate(timeout=1800)
            return proc.returncode, f"after writing {point}", err
        proc = _start("run", str(job), "--run-dir", str(run_dir))
        time.sleep(float(self.rng.uniform(4.0, self.latest_s)))
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        _, err = proc.communicate(timeout=120)
        return proc.returncode, _phase(err), err


def _kill_cycle(job: Path, run_dir: Path, schedule: _Schedule, kills: int) -> Counter[str]:
    """Kill one run up to ``kills`` times (fewer when it finishes first), checking the store
    after each kill; then finish it, and kill and rerun its report."""
    phases: Counter[str] = Counter()
    finished: dict[str, float] = {}
    cells: dict[str, int] = {}
    for _ in range(kills):
        code, where, err = schedule.kill_once(job, run_dir)
        if code == 0:
            break  # the run finished before this kill's time
        assert code == -signal.SIGKILL, err[-3000:]
        phases[where] += 1
        _stored_files_read(run_dir)
        now = _finished_nodes(run_dir)
        assert {n: now[n] for n in finished} == finished, "a finished node was trained again"
        finished = now
        tables = _cell_tables(run_dir)
        assert {c: tables[c] for c in cells} == cells, "a finished cell was rewritten"
        cells = tables
    final = _start("run", str(job), "--run-dir", str(run_dir))
    _, err = final.communicate(timeout=1800)
    assert final.returncode == 0, err[-3000:]
    assert {n: _finished_nodes(run_dir)[n] for n in finished} == finished
    report = _start("report", str(run_dir))
    time.sleep(4)
    if report.poll() is None:
        os.killpg(report.pid, signal.SIGKILL)
        phases["report"] += 1
    report.communicate(timeout=120)
    again = _start("report", str(run_dir))
    _, err = again.communicate(timeout=600)
    assert again.returncode == 0, err[-2000:]
    assert (run_dir / "report" / "index.html").exists()
    return phases


def _same_tables(run_dir: Path, reference: Path, cells: list[str]) -> int:
    """The methods, paired episode keys and (where deterministic) returns of an
    uninterrupted run with the same seeds; returns how many methods' returns were compared."""
    compared = 0
    for cell in cells:
        got = pd.read_parquet(run_dir / "cells" / cell / "episodes.parquet")
        want = pd.read_parquet(reference / "cells" / cell / "episodes.parquet")
        assert sorted(got["method"].unique()) == sorted(want["method"].unique())
        key = ["context_id", "episode_seed"]
        paired = got[got["protocol"] == "paired"]
        wanted = want[want["protocol"] == "paired"]
        assert len(paired) == len(wanted)
        assert set(map(tuple, paired[key].values)) == set(map(tuple, wanted[key].values))
        same = _uninterrupted(run_dir / "cells" / cell, reference / "cells" / cell)
        for method, rows in paired.groupby("method"):
            part = "algo1" if method == "algo1" else "baselines"
            if not all((part, p) in same for p in rows["policy"].unique()):
                continue
            order = ["split", *key]
            a = rows.sort_values(order)["return"].to_numpy()
            b = wanted[wanted["method"] == method].sort_values(order)["return"].to_numpy()
            assert np.array_equal(a, b), f"{cell} {method}: returns differ from the reference"
            compared += 1
    return compared


def _uninterrupted(cell: Path, reference: Path) -> set[tuple[str, str]]:
    """(part, node id) of the nodes that trained as the reference's did: the same env steps
    and the same final training return (a trial resumed mid-way differs in both)."""
    out = set()
    for part in ("algo1", "baselines"):
        got = pd.read_parquet(cell / part / "nodes.parquet").set_index("node_id")
        want = pd.read_parquet(reference / part / "nodes.parquet").set_index("node_id")
        for node_id in got.index.intersection(want.index):
            g, w = got.loc[node_id], want.loc[node_id]
            if g.env_steps == w.env_steps and g.final_return == w.final_return:
                out.add((part, str(node_id)))
    return out


def _kill_anywhere(tmp_path: Path, *, seeds: list[int], depth: int, kills: int, least: int):
    job = _job(tmp_path, seeds=seeds, depth=depth)
    reference = tmp_path / "reference"
    start = time.perf_counter()
    ref = _start("run", str(job), "--run-dir", str(reference))
    _, err = ref.communicate(timeout=1800)
    assert ref.returncode == 0, err[-3000:]
    every = 6 if kills > 12 else 3
    schedule = _Schedule(time.perf_counter() - start, every=every, kills=kills)
    phases: Counter[str] = Counter()
    compared = 0
    # A run that finishes before the schedule's last kill (each resume redoes start-up, so
    # how far a run gets between kills varies with the machine) is followed by another one,
    # from scratch, that the schedule goes on killing: at least ``least`` points in all.
    runs = 0
    while sum(phases.values()) < least and runs < 3:
        run_dir = tmp_path / f"killed-{runs}"
        phases += _kill_cycle(job, run_dir, schedule, kills - sum(phases.values()))
        compared += _same_tables(run_dir, reference, [f"ppo-seed{s}" for s in seeds])
        runs += 1
    print(
        f"kill points ({sum(phases.values())}, {runs} run(s)): {dict(phases)}; "
        f"{compared} method(s) compared return for return"
    )
    assert sum(phases.values()) >= least and len(phases) >= 4, phases
    assert compared >= 1  # the returns check is not vacuous


@pytest.mark.slow
def test_sigkill_anywhere_then_resume_short(tmp_path):
    """The short size: at least 8 kill points (root, inner nodes, store writes, baselines,
    evaluation) of a one-seed comparison."""
    _kill_anywhere(tmp_path, seeds=[0], depth=1, kills=10, least=8)


@pytest.mark.slow
def test_sigkill_anywhere_then_resume(tmp_path):
    _kill_anywhere(tmp_path, seeds=[0, 1], depth=2, kills=24, least=20)
