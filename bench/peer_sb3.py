"""ctxtree's single policy against Stable-Baselines3 with rl-zoo's tuned hyperparameters.

For each env family (dummy-pendulum, dummy-cartpole, dummy-acrobot), each training seed and
each algorithm (PPO, A2C), interleaved in one run:

- SB3 2.9 as a user would run it: ``DummyVecEnv`` of gymnasium's ``FlattenObservation`` over
  ctxtree's own ``ContextualEnv`` (the same contexts, drawn per episode), rl-baselines3-zoo's
  hyperparameters for the base env (``VecNormalize`` where the zoo normalises), ``learn``;
- ctxtree: ``build_algorithm_config(...).build_algo()`` and ``train_policy`` with the F0 and
  F1 critics, the job's defaults;
- the same env steps for both; then every policy plays the same paired, stratified episode
  set (``paired_episode_set``, 400 episodes, greedy) on the CARL envs.

Recorded per family and algorithm: end-to-end env steps/s of training (sampling + learning,
start-up excluded), start-up seconds (building the model/algorithm and evaluating it), what
one ctxtree policy costs outside training in a fresh process (as each Tune trial is), the
greedy return of each, the paired difference ctxtree - SB3 per seed and its 95% t interval
over seeds. Writes ``bench/results/peer_sb3.json``.

    python bench/peer_sb3.py [--seeds 0 1 2] [--scale 1.0] [--families pendulum cartpole acrobot]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym
import numpy as np
import ray
import torch

from ctxtree.envs import env_config, make_env
from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import load_job
from ctxtree.ray_session import start_ray
from ctxtree.statistics import interval_over_seeds
from ctxtree.training.algorithm import build_algorithm_config, train_policy
from ctxtree.training.policy import GreedyPolicy
from ctxtree.training.rollout import paired_episode_set, run_episodes

from common import write_result

torch.set_num_threads(1)
JOBS = Path(__file__).resolve().parents[1] / "jobs"
BUDGETS = {"pendulum": 200_000, "cartpole": 40_000, "acrobot": 100_000}
EPISODES = 400
SLOTS = 32


def _lin(x: float) -> Callable[[float], float]:
    return lambda remaining: remaining * x


# rl-baselines3-zoo, hyperparams/{ppo,a2c}.yml, for the base env of each family.
ZOO: dict[tuple[str, str], dict[str, Any]] = {
    ("ppo", "pendulum"): dict(
        n_envs=4, n_steps=1024, gae_lambda=0.95, gamma=0.9, n_epochs=10, ent_coef=0.0,
        learning_rate=1e-3, clip_range=0.2, use_sde=True, sde_sample_freq=4,
    ),
    ("ppo", "cartpole"): dict(
        n_envs=8, n_steps=32, batch_size=256, gae_lambda=0.8, gamma=0.98, n_epochs=20,
        ent_coef=0.0, learning_rate=_lin(1e-3), clip_range=_lin(0.2),
    ),
    ("ppo", "acrobot"): dict(
        normalize=True, n_envs=16, n_steps=256, gae_lambda=0.94, gamma=0.99, n_epochs=4,
        ent_coef=0.0,
    ),
    ("a2c", "pendulum"): dict(
        normalize=True, n_envs=8, ent_coef=0.0, max_grad_norm=0.5, n_steps=8, gae_lambda=0.9,
        vf_coef=0.4, gamma=0.9, use_rms_prop=True, normalize_advantage=False,
        learning_rate=_lin(7e-4), use_sde=True,
        policy_kwargs=dict(log_std_init=-2, ortho_init=False),
    ),
    ("a2c", "cartpole"): dict(n_envs=8, ent_coef=0.0),
    ("a2c", "acrobot"): dict(normalize=True, n_envs=16, ent_coef=0.0),
}  # fmt: skip


@dataclass
class Run:
    """One trained policy: who, how fast, how good."""

    family: str
    algorithm: str
    learner: str  # sb3, ctxtree-f0, ctxtree-f1
    seed: int
    env_steps: int
    train_s: float
    startup_s: float
    eval_s: float
    returns: list[float]

    @property
    def steps_per_s(self) -> float:
        return self.env_steps / self.train_s


class Setting:
    """A family's job, contexts, env config and its paired episode set."""

    def __init__(self, family: str, scale: float) -> None:
        self.family = family
        self.job = load_job(JOBS / f"dummy-{family}.yaml")
        self.contexts = sample_contexts(self.job.contexts)
        self.cfg = env_config(
            family=self.job.env.family,
            contexts=self.contexts,
            max_episode_steps=self.job.env.max_episode_steps,
        )
        self.budget = int(BUDGETS[family] * scale)
        self.episodes = paired_episode_set(
            self.contexts.ids, self.contexts.groups, episodes=EPISODES, seed=0
        )

    def evaluate(self, act: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> np.ndarray:
        envs = [make_env(self.cfg) for _ in range(SLOTS)]
        return run_episodes(act, envs, self.episodes)


def run_sb3(setting: Setting, algorithm: str, seed: int) -> Run:
    from stable_baselines3 import A2C, PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    hyper = dict(ZOO[(algorithm, setting.family)])
    n_envs, normalize = hyper.pop("n_envs"), hyper.pop("normalize", False)
    start = time.perf_counter()
    env = make_vec_env(
        lambda: gym.wrappers.FlattenObservation(make_env(setting.cfg)), n_envs=n_envs, seed=seed
    )
    if normalize:
        env = VecNormalize(env)
    model = {"ppo": PPO, "a2c": A2C}[algorithm]("MlpPolicy", env, seed=seed, **hyper)
    built = time.perf_counter()
    model.learn(total_timesteps=setting.budget)
    trained = time.perf_counter()

    def act(obs: np.ndarray, context: np.ndarray) -> np.ndarray:
        flat = np.concatenate([context, obs], axis=1)  # FlattenObservation: sorted keys
        if normalize:
            flat = env.normalize_obs(flat)
        return model.predict(flat, deterministic=True)[0]

    returns = setting.evaluate(act)
    return Run(
        family=setting.family,
        algorithm=algorithm,
        learner="sb3",
        seed=seed,
        env_steps=int(model.num_timesteps),
        train_s=trained - built,
        startup_s=built - start,
        eval_s=time.perf_counter() - trained,
        returns=returns.tolist(),
    )


def run_ctxtree(setting: Setting, algorithm: str, architecture: str, seed: int) -> Run:
    start = time.perf_counter()
    algo = build_algorithm_config(
        job=setting.job,
        contexts=setting.contexts,
        architecture=architecture,
        algorithm=algorithm,
        seed=seed,
    ).build_algo()
    built = time.perf_counter()
    try:
        result = train_policy(algo, env_steps=setting.budget)
        trained = time.perf_counter()
        policy = GreedyPolicy(algo.get_module())
        returns = setting.evaluate(policy.act)
    finally:
        algo.stop()
    return Run(
        family=setting.family,
        algorithm=algorithm,
        learner=f"ctxtree-{architecture}",
        seed=seed,
        env_steps=result.env_steps,
        train_s=trained - built,
        startup_s=built - start,
        eval_s=time.perf_counter() - trained,
        returns=returns.tolist(),
    )


@ray.remote(num_cpus=1, max_calls=1)  # a fresh worker process per call, as a Tune trial
def _cold_policy(job_path: str) -> dict[str, float]:
    """Build, checkpoint and stop one policy in a fresh process: what a tree node pays."""
    import tempfile

    from ctxtree.training.algorithm import build_algorithm_config as build

    job = load_job(job_path)
    contexts = sample_contexts(job.contexts)
    start = time.perf_counter()
    algo = build(job=job, contexts=contexts).build_algo()
    built = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        algo.save_to_path(tmp)
    saved = time.perf_counter()
    algo.stop()
    return {"build_s": built - start, "checkpoint_s": saved - built}


def cold_start(family: str, repeats: int = 3) -> dict[str, float]:
    """Median seconds a fresh process spends on one policy outside training.

    ``process_s`` is the whole call from the driver (worker start-up, imports of torch and
    RLlib, deserialising the job, building, checkpointing, stopping); ``build_s`` and
    ``checkpoint_s`` its parts measured inside.
    """
    rows = []
    for _ in range(repeats):
        start = time.perf_counter()
        parts = ray.get(_cold_policy.remote(str(JOBS / f"dummy-{family}.yaml")))
        rows.append(parts | {"process_s": time.perf_counter() - start})
    return {k: statistics.median(r[k] for r in rows) for k in rows[0]}


def summarise(runs: list[Run]) -> dict[str, dict[str, Any]]:
    """Per family/algorithm/learner: steps/s, start-up, return, paired difference to SB3."""
    out: dict[str, dict[str, Any]] = {}
    keys = sorted({(r.family, r.algorithm) for r in runs})
    for family, algorithm in keys:
        group = [r for r in runs if (r.family, r.algorithm) == (family, algorithm)]
        sb3 = {r.seed: r for r in group if r.learner == "sb3"}
        row: dict[str, Any] = {}
        for learner in sorted({r.learner for r in group}):
            mine = [r for r in group if r.learner == learner]
            entry = {
                "steps_per_s_median": statistics.median(r.steps_per_s for r in mine),
                "startup_s_median": statistics.median(r.startup_s for r in mine),
                "eval_s_median": statistics.median(r.eval_s for r in mine),
                "return_per_seed": {r.seed: float(np.mean(r.returns)) for r in mine},
            }
            if learner != "sb3":
                ratios = [r.steps_per_s / sb3[r.seed].steps_per_s for r in mine if r.seed in sb3]
                diffs = [
                    float(np.mean(np.subtract(r.returns, sb3[r.seed].returns)))
                    for r in mine
                    if r.seed in sb3
                ]
                mean, low, high = interval_over_seeds(diffs)
                entry |= {
                    "speed_ratio_vs_sb3_median": statistics.median(ratios),
                    "paired_diff_per_seed": diffs,
                    "paired_diff_mean": mean,
                    "paired_diff_95": [low, high],
                }
            row[learner] = entry
        out[f"{family}/{algorithm}"] = row
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--scale", type=float, default=1.0, help="budget multiplier")
    parser.add_argument("--families", nargs="+", default=list(BUDGETS))
    parser.add_argument("--algorithms", nargs="+", default=["ppo", "a2c"])
    parser.add_argument("--name", default="peer_sb3", help="result file bench/results/NAME.json")
    args = parser.parse_args()
    start_ray()
    settings = {f: Setting(f, args.scale) for f in args.families}
    runs: list[Run] = []
    for seed in args.seeds:
        for family, setting in settings.items():
            for algorithm in args.algorithms:
                for learner in ("sb3", "f1", "f0"):
                    run = (
                        run_sb3(setting, algorithm, seed)
                        if learner == "sb3"
                        else run_ctxtree(setting, algorithm, learner, seed)
                    )
                    runs.append(run)
                    print(
                        f"seed {seed} {family:<9} {algorithm} {run.learner:<11} "
                        f"{run.steps_per_s:7.0f} steps/s  start-up {run.startup_s:5.1f} s  "
                        f"eval {run.eval_s:5.1f} s  return {np.mean(run.returns):9.1f}",
                        flush=True,
                    )
    summary = summarise(runs)
    cold = {family: cold_start(family) for family in args.families}
    print("fresh-process overhead per policy:", cold, flush=True)
    ppo_f1 = [summary[f"{f}/ppo"]["ctxtree-f1"] for f in args.families if f"{f}/ppo" in summary]
    worst_speed = min(e["speed_ratio_vs_sb3_median"] for e in ppo_f1)
    speed_ok = all(
        e["speed_ratio_vs_sb3_median"] >= 1.5
        for row in summary.values()
        for k, e in row.items()
        if k != "sb3"
    )
    return_ok = all(
        not e["paired_diff_95"][0] < 0  # NaN (one seed) counts as not shown
        and np.isfinite(e["paired_diff_95"][0])
        for row in summary.values()
        for k, e in row.items()
        if k != "sb3"
    )
    write_result(
        name=args.name,
        metric="ctxtree PPO (F1) end-to-end env steps/s over SB3 PPO's, worst family (median "
        "over seeds); pass also needs every ctxtree variant >= 1.5x and its paired return "
        "difference's 95% interval over seeds not below 0",
        value=round(worst_speed, 3),
        unit="x",
        target=">= 1.5x SB3 steps/s, return >= SB3's (95% interval over seeds not below 0)",
        passed=speed_ok and return_ok,
        details={
            "seeds": args.seeds,
            "budgets": {f: s.budget for f, s in settings.items()},
            "episodes": EPISODES,
            "speed_target_met": speed_ok,
            "return_target_met": return_ok,
            "summary": summary,
            "cold_start_per_policy": cold,
            "runs": [asdict(r) | {"returns": float(np.mean(r.returns))} for r in runs],
        },
    )


if __name__ == "__main__":
    main()
