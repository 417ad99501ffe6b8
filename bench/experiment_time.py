"""Experiment time: the full Dummy-Pendulum comparison at a converged budget (every method,
each baseline with the F0 and the F1 critic, 5 training seeds, N = 200 contexts) on this
machine, end to end through ``ctxtree run``.

Reports the wall time of the whole comparison (training, both protocols on training and
held-out contexts) and Algorithm 1's total env steps over pi_base's in every seed's cell
(the tree's spend varies by seed: a probed split that is undone stops early); the target
is judged on the largest. Targets (issue 22):
<= 30 min on 2 CPUs, and Algorithm 1's env steps <= 2x pi_base's.

    python bench/experiment_time.py [--steps N] [--set KEY=VALUE ...] [--repeats 1]

``--steps`` is the env steps per full-data policy: by default the converged budget that
``scripts/reproduce.sh``'s Pendulum pilot found (``docs/results/budgets/pendulum``), else
200k. The value is the median wall time over the repeats (min and all runs in details).
Any ``--set`` is passed to ``ctxtree run`` after the defaults below. ``--smoke`` runs one
seed of pi_base and Algorithm 1 at 2k env steps with few evaluation episodes.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from common import bench_parser, write_result

ROOT = Path(__file__).resolve().parents[1]
JOB = ROOT / "jobs" / "dummy-pendulum.yaml"
DEFAULTS = ["experiment.seeds=[0,1,2,3,4]", "tree.budget=proportional"]
PILOT_BUDGET = ROOT / "docs" / "results" / "budgets" / "pendulum"
TARGET_MIN, TARGET_RATIO = 30.0, 2.0
SMOKE = [
    "experiment.seeds=[0]",
    "experiment.methods=[base,algo1]",
    "experiment.baseline_architecture=[f0]",
    "experiment.episodes=10",
    "experiment.n_mc=4",
    "experiment.held_out=false",
    "tree.max_depth=1",
]


def default_steps() -> int:
    """The Pendulum pilot's converged budget, else 200k env steps."""
    return int(PILOT_BUDGET.read_text()) if PILOT_BUDGET.exists() else 200_000


def run_once(run_dir: str, overrides: list[str]) -> float:
    """Wall seconds of one ``ctxtree run`` of the comparison into a fresh ``run_dir``."""
    cmd = [sys.executable, "-m", "ctxtree", "run", str(JOB), "--run-dir", run_dir]
    cmd += [a for o in overrides for a in ("--set", o)]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    start = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, cwd=ROOT)
    return time.perf_counter() - start


def _cells(run_dir: Path) -> dict[str, pd.DataFrame]:
    """Each seed's cell of the comparison: its methods table (method, env_steps, wall_s)."""
    paths = sorted(run_dir.glob("cells/*/methods.parquet"))
    return {path.parent.name: pd.read_parquet(path) for path in paths}


def per_cell(cells: dict[str, pd.DataFrame], column: str) -> dict[str, dict[str, float]]:
    """One column of every cell's methods table, by method (the probed tree's env steps
    differ from seed to seed)."""
    return {cell: dict(zip(m["method"], m[column], strict=True)) for cell, m in cells.items()}


def root_speeds(run_dir: Path) -> dict[str, float]:
    """Each cell's root's env steps per trial second: how fast this machine trained (a
    shared machine's speed drifts; the minutes compare only at equal speeds)."""
    out = {}
    for path in sorted(run_dir.glob("cells/*/algo1/nodes.parquet")):
        root = pd.read_parquet(path).set_index("node_id").loc["0"]
        out[path.parents[1].name] = round(float(root["env_steps"] / root["wall_s"]), 1)
    return out


def main() -> None:
    parser = bench_parser(__doc__)
    parser.add_argument("--set", action="append", default=[], help="extra job overrides")
    parser.add_argument("--steps", type=int, default=None, help="env steps per policy")
    parser.add_argument("--repeats", type=int, default=1, help="full runs (fresh run dirs)")
    args = parser.parse_args()
    if args.smoke:
        args.steps, args.set = 2000, SMOKE + args.set
    steps_per_policy = args.steps or default_steps()
    budget = [
        f"training.env_steps={steps_per_policy}",
        f"tree.min_node_steps={steps_per_policy // 4}",
    ]
    overrides = DEFAULTS + budget + args.set
    walls = []
    for _ in range(args.repeats):
        run_dir = tempfile.mkdtemp(prefix="ctxtree-exp-bench-")
        walls.append(run_once(run_dir, overrides))
    tables = _cells(Path(run_dir))
    cells = per_cell(tables, "env_steps")
    ratio = max(c["algo1"] / c["base"] for c in cells.values())
    minutes = statistics.median(walls) / 60
    trial_s = sum(float(m["wall_s"].sum()) for m in tables.values())
    path = write_result(
        name="experiment_time",
        metric="wall time of the full Dummy-Pendulum comparison (every method, both critics, "
        "5 seeds, N=200) at a converged budget, 2 CPUs",
        value=round(minutes, 2),
        unit="min",
        target=f"<= {TARGET_MIN:.0f} min and algo1 env steps <= {TARGET_RATIO:.0f}x pi_base",
        passed=minutes <= TARGET_MIN and ratio <= TARGET_RATIO,
        details={
            "overrides": overrides,
            "wall_min": {
                "min": round(min(walls) / 60, 2),
                "median": round(minutes, 2),
                "all": [round(w / 60, 2) for w in walls],
            },
            "env_steps_per_cell": cells,
            "algo1_over_base_env_steps_per_cell": {
                cell: round(c["algo1"] / c["base"], 3) for cell, c in cells.items()
            },
            "algo1_over_base_env_steps": round(ratio, 3),
            "policy_wall_s_per_cell": {
                cell: {m: round(w, 1) for m, w in walls.items()}
                for cell, walls in per_cell(tables, "wall_s").items()
            },
            # how full the CPUs were (of the last run): trial seconds over CPU seconds
            "trial_s_over_cpu_s": round(trial_s / (walls[-1] * (os.cpu_count() or 1)), 3),
            "root_env_steps_per_s": root_speeds(Path(run_dir)),
        },
        smoke=args.smoke,
    )
    print(f"median {minutes:.1f} min, algo1/base env steps {ratio:.2f}; wrote {path}")


if __name__ == "__main__":
    main()
