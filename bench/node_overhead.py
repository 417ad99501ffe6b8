"""A tree node's overhead outside training, measured inside a real tree run (target <= 2 s).

Runs ``ctxtree run`` on a tree job (``jobs/unbalanced-toy.yaml``: 7 nodes) and reads every
trial's own timestamps from the run's Tune experiment (``tune/tree/*/result.json``):

- **start**: from the moment the driver proposed the node to Tune (``proposed_at``), or the
  previous trial's last report on the same process if that came later (a reused process,
  ``reuse_actors``: Tune's hand-off), to the trial's function running: for the first trial
  in a process this holds Ray's start of the process, its imports (torch, RLlib, Tune) and
  the trainable's deserialisation;
- **build**: trial start to the first sample: the plan read from the store, the algorithm
  built (in a fresh process this includes ``torch._dynamo``'s import, which torch's
  optimisers trigger on first use), a checkpoint or the parent's weights restored;
- **finish**: the last sample to the trial's last report: the final checkpoint and report.

Not counted: the driver's embedding, clustering and judging (``tree_scale``). A trial that
waited for a free CPU counts its wait in ``start`` only on a reused process (where the wait
ends at the previous trial's end). Value: the mean per node of start + build + finish; the
details give each part per node and for first-in-process and reused trials.

    python bench/node_overhead.py [--job jobs/unbalanced-toy.yaml] [--smoke]
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from common import bench_parser, write_result

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 2.0


def trial_rows(run_dir: Path) -> list[dict[str, float]]:
    """Each tree trial's last reported row (the timestamps are in every row)."""
    rows = []
    for result in sorted((run_dir / "tune" / "tree").glob("*/result.json")):
        lines = result.read_text().splitlines()
        if lines:
            rows.append(json.loads(lines[-1]))
    return rows


def overheads(rows: list[dict[str, float]]) -> list[dict[str, float]]:
    """Per trial: start, build, finish seconds and whether it was its process's first."""
    out: list[dict[str, float]] = []
    last_on: dict[int, float] = {}
    for row in sorted(rows, key=lambda r: r["trial_start"]):
        pid = int(row["pid"])
        first = pid not in last_on
        begin = row["proposed_at"] if first else max(row["proposed_at"], last_on[pid])
        out.append(
            {
                "node_id": row["node_id"],
                "first_in_process": first,
                "process_started_before_proposal_s": row["proposed_at"] - row["process_start"],
                "start_s": row["trial_start"] - begin,
                "build_s": row["train_start"] - row["trial_start"],
                "finish_s": row["now"] - row["train_end"],
                "train_s": row["train_end"] - row["train_start"],
            }
        )
        out[-1]["overhead_s"] = out[-1]["start_s"] + out[-1]["build_s"] + out[-1]["finish_s"]
        last_on[pid] = row["now"]
    return out


def _summary(rows: list[dict[str, float]]) -> dict[str, float]:
    keys = ("start_s", "build_s", "finish_s", "overhead_s", "train_s")
    return {k: round(statistics.mean(r[k] for r in rows), 3) for k in keys} | {"n": len(rows)}


def main() -> None:
    parser = bench_parser(__doc__)
    parser.add_argument("--job", default=str(ROOT / "jobs" / "unbalanced-toy.yaml"))
    parser.add_argument("--env-steps", type=int, default=None, help="the root's budget")
    args = parser.parse_args()
    if args.smoke:
        args.env_steps = 2000
    with tempfile.TemporaryDirectory(prefix="ctxtree-node-overhead-") as tmp:
        run_dir = Path(tmp) / "run"
        cmd = [sys.executable, "-m", "ctxtree", "run", args.job, "--run-dir", str(run_dir)]
        if args.env_steps:
            cmd += ["--set", f"training.env_steps={args.env_steps}"]
        subprocess.run(cmd, check=True, env={**os.environ, "OMP_NUM_THREADS": "1"}, cwd=ROOT)
        per_trial = overheads(trial_rows(run_dir))
    for r in per_trial:
        print(
            f"{r['node_id']:<8} {'first' if r['first_in_process'] else 'reused':<6} "
            f"start {r['start_s']:5.2f} s  build {r['build_s']:5.2f} s  "
            f"finish {r['finish_s']:5.2f} s  (training {r['train_s']:6.2f} s)"
        )
    every = _summary(per_trial)
    first = [r for r in per_trial if r["first_in_process"]]
    reused = [r for r in per_trial if not r["first_in_process"]]
    print(f"mean overhead per node {every['overhead_s']:.2f} s over {every['n']} trials")
    path = write_result(
        name="node_overhead",
        metric="a tree node's mean seconds outside training in a real tree run (process start "
        "or hand-off, build and restore, final checkpoint and report)",
        value=every["overhead_s"],
        unit="s",
        target=f"<= {TARGET_S:.0f} s per node",
        passed=every["overhead_s"] <= TARGET_S,
        details={
            "job": Path(args.job).name,
            "env_steps_root": args.env_steps,
            "all": every,
            "first_in_process": _summary(first) if first else None,
            "reused_process": _summary(reused) if reused else None,
            "per_trial": per_trial,
        },
        smoke=args.smoke,
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
