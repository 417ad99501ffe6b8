"""Tree wall time over its lower bound: how much the tree's scheduling (one Tuner per level,
each level waiting for its slowest node) costs on top of the trials themselves.

The job is a depth-2 binary tree with siblings of very different sizes under
``budget: proportional``: 200 toy contexts in four groups of 120/40/30/10, split by raw
K-means (K = 2) on c1 at the root (160/40) and on c2 below, and the paper's rule with
epsilon 1 so every child splits once. Node budgets are then 20k, 16k/4k, 12k/4k/3k/1k.

The lower bound is ``max(critical path, total trial-seconds / CPUs)``: the longest chain of
trial durations from the root to a leaf, or all trials packed perfectly on the CPUs. The
value is the span from the root trial's start to the last trial's end over that bound.
Target <= 1.15.

    python bench/tree_wall.py [--repeats 2] [--cluster]

``--cluster`` runs it (once more) on the two-node local cluster (``deploy/local_cluster.sh``,
1 CPU per node) through ``ray job submit``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas as pd
import yaml

from common import write_result

ROOT = Path(__file__).resolve().parents[1]
TARGET = 1.15
CPUS = 2
GROUPS = [  # (first id, last id, c1 mean, c2 mean)
    (0, 119, -5.0, 4.0),
    (120, 159, -5.0, 5.0),
    (160, 189, 5.0, 4.0),
    (190, 199, 5.0, 5.0),
]


def job_yaml(path: Path, env_steps: int) -> Path:
    """The unbalanced depth-2 toy tree job."""

    def feature(name: str, col: int) -> dict:
        ranges = [
            {"ids": [a, b], "dist": "normal", "mean": g[col], "std": 0.05} for a, b, *g in GROUPS
        ]
        return {"name": name, "kind": "effective", "ranges": ranges}

    job = {
        "name": "tree-wall",
        "description": "Depth-2 tree with siblings of very different sizes (bench/tree_wall.py).",
        "env": {"family": "toy"},
        "contexts": {"n": 200, "seed": 0, "features": [feature("c1", 0), feature("c2", 1)]},
        "training": {"algorithm": "ppo", "env_steps": env_steps},
        "clustering": {"metric": "raw", "k": 2},
        "tree": {
            "rule": "paper",
            "epsilon": 1.0,
            "max_depth": 2,
            "budget": "proportional",
            "min_node_steps": 1000,
            "prune": False,
        },
    }
    path.write_text(yaml.safe_dump(job, sort_keys=False))
    return path


def bound_ratio(nodes: pd.DataFrame, cpus: int) -> dict[str, float]:
    """Span of the tree's trials over max(critical path, trial-seconds / CPUs)."""
    nodes = nodes.set_index("node_id")
    dur = nodes["trial_end"] - nodes["trial_start"]

    def path_s(node_id: str) -> float:
        parent = nodes.loc[node_id, "parent_id"]
        return float(dur[node_id]) + (path_s(parent) if isinstance(parent, str) else 0.0)

    leaves = [n for n in nodes.index if n not in set(nodes["parent_id"].dropna())]
    critical = max(path_s(n) for n in leaves)
    packed = float(dur.sum()) / cpus
    span = float(nodes["trial_end"].max() - nodes["trial_start"].min())
    bound = max(critical, packed)
    return {
        "ratio": span / bound,
        "span_s": span,
        "critical_path_s": critical,
        "trial_s_per_cpu": packed,
        "nodes": len(nodes),
    }


def run_local(job: Path, run_dir: Path) -> pd.DataFrame:
    cmd = [sys.executable, "-m", "ctxtree", "run", str(job), "--run-dir", str(run_dir)]
    subprocess.run(cmd, check=True, env={**os.environ, "OMP_NUM_THREADS": "1"}, cwd=ROOT)
    return pd.read_parquet(run_dir / "nodes.parquet")


def run_cluster(job: Path, run_dir: Path, state: Path) -> pd.DataFrame:
    """The same job submitted to a fresh two-node local cluster (1 CPU per node)."""
    script = ROOT / "deploy" / "local_cluster.sh"
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    subprocess.run(["bash", str(script), "start", str(state)], check=True, env=env)
    try:
        for line in (state / "env").read_text().splitlines():
            key, value = line.removeprefix("export ").split("=", 1)
            env[key] = value
        cmd = ["ray", "job", "submit", "--working-dir", ".", "--", "python", "-m", "ctxtree"]
        cmd += ["run", str(job), "--run-dir", str(run_dir)]
        subprocess.run(cmd, check=True, env=env, cwd=ROOT)
    finally:
        subprocess.run(["bash", str(script), "stop", str(state)], check=False, env=env)
    return pd.read_parquet(run_dir / "nodes.parquet")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--env-steps", type=int, default=20_000, help="the root's budget")
    parser.add_argument("--cluster", action="store_true", help="also on the two-node cluster")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="ctxtree-tree-wall-") as tmp:
        job = job_yaml(Path(tmp) / "tree-wall.yaml", args.env_steps)
        local = [
            bound_ratio(run_local(job, Path(tmp) / f"local-{i}"), CPUS) for i in range(args.repeats)
        ]
        cluster = (
            [bound_ratio(run_cluster(job, Path(tmp) / "cluster", Path(tmp) / "state"), CPUS)]
            if args.cluster
            else []
        )
    for r in local + cluster:
        print({k: round(v, 2) for k, v in r.items()})
    value = statistics.median(r["ratio"] for r in local)
    path = write_result(
        name="tree_wall",
        metric="tree wall time / max(critical path, trial-seconds / CPUs), depth-2 unbalanced "
        "tree, 2 CPUs (median)",
        value=round(value, 3),
        unit="x",
        target=f"<= {TARGET}",
        passed=value <= TARGET and all(r["ratio"] <= TARGET for r in cluster),
        details={
            "local": local,
            "two_node_cluster": cluster or "not run (--cluster)",
            "scheduling": "one Tuner per tree level; a level starts when all of the last "
            "level's nodes are done",
            "env_steps_root": args.env_steps,
        },
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
