"""Tree wall time over its lower bound: how much the tree's scheduling costs on top of the
trials themselves (the tree is one Tune experiment; a node's children start as soon as it
is expanded, whatever the rest of its level is doing).

The job is ``jobs/unbalanced-toy.yaml``: a depth-2 binary tree with siblings of very
different sizes under ``budget: proportional`` (200 toy contexts in groups of 120/40/30/10;
node budgets 20k, 16k/4k, 12k/4k/3k/1k env steps at the default root budget).

The lower bound is ``max(critical path, total trial-seconds / CPUs)``: the longest chain of
trial durations from the root to a leaf, or all trials packed perfectly on the CPUs. The
value is the span from the root trial's start to the last trial's end over that bound.
Target <= 1.15.

    python bench/tree_wall.py [--repeats 2] [--cluster]

``--cluster`` runs it (once more) on the two-node local cluster (``deploy/local_cluster.sh``,
1 CPU per node) through ``ray job submit``.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas as pd

from common import bench_parser, write_result

ROOT = Path(__file__).resolve().parents[1]
JOB = ROOT / "jobs" / "unbalanced-toy.yaml"
TARGET = 1.15
CPUS = 2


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


def run_local(job: list[str], run_dir: Path) -> pd.DataFrame:
    cmd = [sys.executable, "-m", "ctxtree", "run", *job, "--run-dir", str(run_dir)]
    subprocess.run(cmd, check=True, env={**os.environ, "OMP_NUM_THREADS": "1"}, cwd=ROOT)
    return pd.read_parquet(run_dir / "nodes.parquet")


def run_cluster(job: list[str], run_dir: Path, state: Path) -> pd.DataFrame:
    """The same job submitted to a fresh two-node local cluster (1 CPU per node)."""
    script = ROOT / "deploy" / "local_cluster.sh"
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    subprocess.run(["bash", str(script), "start", str(state)], check=True, env=env)
    try:
        for line in (state / "env").read_text().splitlines():
            key, value = line.removeprefix("export ").split("=", 1)
            env[key] = value
        cmd = ["ray", "job", "submit", "--working-dir", ".", "--", "python", "-m", "ctxtree"]
        cmd += ["run", *job, "--run-dir", str(run_dir)]
        subprocess.run(cmd, check=True, env=env, cwd=ROOT)
    finally:
        subprocess.run(["bash", str(script), "stop", str(state)], check=False, env=env)
    return pd.read_parquet(run_dir / "nodes.parquet")


def main() -> None:
    parser = bench_parser(__doc__)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--env-steps", type=int, default=20_000, help="the root's budget")
    parser.add_argument("--cluster", action="store_true", help="also on the two-node cluster")
    args = parser.parse_args()
    if args.smoke:
        args.repeats, args.env_steps = 1, 2000
    with tempfile.TemporaryDirectory(prefix="ctxtree-tree-wall-") as tmp:
        job = [str(JOB), "--set", f"training.env_steps={args.env_steps}"]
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
            "scheduling": "one Tune experiment for the whole tree; a node's children are "
            "proposed as soon as it is expanded",
            "env_steps_root": args.env_steps,
        },
        smoke=args.smoke,
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
