"""Speed and return of ctxtree's single policy under hyperparameter variants (defaults choice).

Each variant is a name and ``key=value`` overrides of the job's training section: a
hyperparameter (``lr=0.001``, ``minibatch_size=256``, set in ``training.common``),
``num_envs_per_env_runner=16``, ``architecture=f0``, A2C's ``standardize_advantages=false``
(set in ``training.a2c``), or a model field
(``model.action_std=free``); a variant without overrides is ctxtree's defaults. For each
seed the variants run one after another (interleaved), each trained for ``--steps`` env
steps and evaluated greedily on the same paired, stratified episode set (100 episodes).
Writes ``bench/results/defaults_sweep_<family>_<algorithm>.json``.

    python bench/defaults_sweep.py --family cartpole --algorithm ppo --steps 40000 \\
        --variant "defaults:" --variant "old:num_envs_per_env_runner=4 minibatch_size=128"
    python bench/defaults_sweep.py --smoke    # cartpole, 2k steps, defaults vs F0, one seed
"""

from __future__ import annotations

import os
import statistics
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
import torch
import yaml

from ctxtree.envs import env_config, make_env
from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import parse_job
from ctxtree.ray_session import start_ray
from ctxtree.training.algorithm import build_algorithm_config, train_policy
from ctxtree.training.policy import GreedyPolicy
from ctxtree.training.rollout import paired_episode_set, run_episodes

from common import bench_parser, write_result

torch.set_num_threads(1)
JOBS = Path(__file__).resolve().parents[1] / "jobs"
TOP_LEVEL = {"num_envs_per_env_runner", "architecture"}
A2C_ONLY = {"standardize_advantages"}


def variant_job(job_path: Path, algorithm: str, overrides: str) -> Any:
    """The job with ``training.algorithm`` and the variant's overrides applied (validated)."""
    data = yaml.safe_load(job_path.read_text())
    training = data.setdefault("training", {})
    training["algorithm"] = algorithm
    for item in overrides.split():
        key, _, raw = item.partition("=")
        value = yaml.safe_load(raw)
        if key in TOP_LEVEL:
            training[key] = value
        elif key in A2C_ONLY:
            training.setdefault("a2c", {})[key] = value
        elif key.startswith("model."):
            training.setdefault("model", {})[key.removeprefix("model.")] = value
        else:
            training.setdefault("common", {})[key] = value
    return parse_job(data)


def run_variant(job: Any, *, steps: int, seed: int, episodes: int) -> dict[str, float]:
    """Train one policy, then play the paired episode set greedily."""
    contexts = sample_contexts(job.contexts)
    algo = build_algorithm_config(job=job, contexts=contexts, seed=seed).build_algo()
    try:
        start = time.perf_counter()
        result = train_policy(algo, env_steps=steps)
        train_s = time.perf_counter() - start
        cfg = env_config(
            family=job.env.family, contexts=contexts, max_episode_steps=job.env.max_episode_steps
        )
        plan = paired_episode_set(contexts.ids, contexts.groups, episodes=episodes, seed=0)
        envs = [make_env(cfg) for _ in range(32)]
        returns = run_episodes(GreedyPolicy(algo.get_module()).act, envs, plan)
    finally:
        algo.stop()
    return {"steps_per_s": result.env_steps / train_s, "return": float(np.mean(returns))}


def main() -> None:
    parser = bench_parser(__doc__)
    parser.add_argument("--family", help="dummy-<family>.yaml in jobs/ (required)")
    parser.add_argument("--algorithm", default="ppo", choices=["ppo", "a2c", "appo"])
    parser.add_argument("--steps", type=int, help="env steps per policy (required)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--variant", action="append", help="NAME:k=v k=v ... (required)")
    parser.add_argument("--name", help="result name (default defaults_sweep_FAMILY_ALGORITHM)")
    args = parser.parse_args()
    if args.smoke:
        args.family, args.steps, args.seeds, args.episodes = "cartpole", 2000, [0], 4
        args.variant = args.variant or ["defaults:", "f0:architecture=f0"]
    if not (args.family and args.steps and args.variant):
        parser.error("--family, --steps and --variant are required (or --smoke)")
    variants = dict(v.partition(":")[::2] for v in args.variant)
    jobs = {
        name: variant_job(JOBS / f"dummy-{args.family}.yaml", args.algorithm, overrides)
        for name, overrides in variants.items()
    }  # every variant validated before anything trains
    start_ray()
    rows: dict[str, list[dict[str, float]]] = {name: [] for name in variants}
    for seed in args.seeds:
        for name, job in jobs.items():
            row = run_variant(job, steps=args.steps, seed=seed, episodes=args.episodes)
            rows[name].append(row | {"seed": seed})
            print(
                f"seed {seed} {name:<12} {row['steps_per_s']:7.0f} steps/s  "
                f"return {row['return']:9.1f}",
                flush=True,
            )
    summary = {
        name: {
            "overrides": variants[name],
            "steps_per_s_median": statistics.median(r["steps_per_s"] for r in runs),
            "return_mean": statistics.mean(r["return"] for r in runs),
            "runs": runs,
        }
        for name, runs in rows.items()
    }
    first, *others = list(summary)
    ratio = (
        summary[first]["steps_per_s_median"] / summary[others[0]]["steps_per_s_median"]
        if others
        else 1.0
    )
    write_result(
        name=args.name or f"defaults_sweep_{args.family}_{args.algorithm}",
        metric=f"median steps/s of variant '{first}' over '{others[0] if others else first}'; "
        "every variant's steps/s and paired greedy return per seed in details",
        value=round(ratio, 3),
        unit="x",
        target=None,
        passed=None,
        details={"steps": args.steps, "seeds": args.seeds, "variants": summary},
        smoke=args.smoke,
    )


if __name__ == "__main__":
    main()
