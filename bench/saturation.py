"""Saturation: can a setting tell methods apart? pi_base with the F1 critic, per true group,
against the episode cap.

Trains one contextual PPO policy (F1 critic, ctxtree's defaults) on every context of a job
for its budget, per seed, and plays a seeded, stratified set of greedy episodes; a setting
discriminates when pi_base stays measurably below the cap on at least one true group (the
group's mean, upper end of its 95% interval over seeds, below the cap). The seeds here are
10.. (never the seeds the results report).

    python bench/saturation.py --job jobs/dummy-cartpole-500.yaml [--env-steps 100000]
    python bench/saturation.py --smoke   # seconds: a tiny budget, checks that it runs
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")

from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import load_job
from ctxtree.statistics import interval_over_seeds
from ctxtree.training.policy import GreedyPolicy
from ctxtree.training.rollout import episode_envs, paired_episode_set, run_episodes
from ctxtree.training.single_policy import TrainRequest, train_single_policy

from common import bench_parser, write_result

ROOT = Path(__file__).resolve().parents[1]


def group_returns(job, checkpoint: str, *, episodes: int, seed: int) -> dict[str, float]:
    """Mean greedy return per true group on a stratified, seeded episode set."""
    contexts = sample_contexts(job.contexts)
    plan = paired_episode_set(contexts.ids, contexts.groups, episodes=episodes, seed=seed)
    envs = episode_envs(
        family=job.env.family, contexts=contexts, max_episode_steps=job.env.max_episode_steps
    )
    returns = run_episodes(GreedyPolicy.load(checkpoint).act, envs, plan)
    group_of = dict(zip(contexts.ids.tolist(), contexts.groups.tolist(), strict=True))
    groups = np.array([group_of[e.context_id] for e in plan])
    return {str(g): float(returns[groups == g].mean()) for g in np.unique(groups)}


def main() -> int:
    parser = bench_parser(__doc__)
    parser.add_argument("--job", default=str(ROOT / "jobs" / "dummy-cartpole-500.yaml"))
    parser.add_argument("--env-steps", type=int, default=None)
    parser.add_argument("--seeds", type=int, nargs="+", default=[10, 11, 12])
    parser.add_argument("--episodes", type=int, default=200)
    args = parser.parse_args()
    if args.smoke:
        args.env_steps, args.seeds, args.episodes = 2000, [10], 10
    job = load_job(args.job)
    steps = args.env_steps or job.training.env_steps
    cap = job.env.max_episode_steps
    per_seed: dict[int, dict[str, float]] = {}
    for seed in args.seeds:
        seeded = job.model_copy(update={"training": job.training.model_copy(update={"seed": seed})})
        with tempfile.TemporaryDirectory() as out:
            summary = train_single_policy(
                TrainRequest(job=seeded, out=f"{out}/base", architecture="f1", env_steps=steps)
            )
            per_seed[seed] = group_returns(
                seeded, summary.checkpoint, episodes=args.episodes, seed=1000 + seed
            )
        print(f"seed {seed}: {per_seed[seed]}", flush=True)
    groups = sorted(per_seed[args.seeds[0]])
    table = {}
    for g in groups:
        mean, low, high = interval_over_seeds([per_seed[s][g] for s in args.seeds])
        table[g] = {"mean": mean, "low": low, "high": high}
    below = {
        g: v["high"] < cap if not np.isnan(v["high"]) else v["mean"] < cap for g, v in table.items()
    }
    worst = min(table, key=lambda g: table[g]["mean"])
    print(
        f"{job.name}: cap {cap}; "
        + "; ".join(
            f"{g} {v['mean']:.1f} [{v['low']:.1f}, {v['high']:.1f}]" for g, v in table.items()
        )
    )
    write_result(
        name=f"saturation_{job.name}",
        metric="pi_base (F1) mean greedy return of its worst true group, over seeds",
        value=table[worst]["mean"],
        unit="return",
        target=f"below the {cap}-step cap (95% interval over seeds) on at least one group",
        passed=any(below.values()),
        details={
            "job": job.name,
            "env_steps": steps,
            "seeds": args.seeds,
            "episodes": args.episodes,
            "cap": cap,
            "groups": table,
            "below_cap": below,
            "per_seed": {str(s): v for s, v in per_seed.items()},
        },
        smoke=args.smoke,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
