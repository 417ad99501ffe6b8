"""A fair race: ctxtree's single policy against Stable-Baselines3 with rl-zoo's hyperparameters.

For each env family (dummy-pendulum 200k env steps, dummy-cartpole 40k, dummy-acrobot 100k),
each training seed and each algorithm, interleaved in one run:

- SB3 2.9 on the **identical env** (``sb3-identical``): the numpy vector env RLlib trains on,
  behind SB3's ``VecEnv`` API (``bench/sb3_env.py``: SB3's same-step autoreset and
  ``terminal_observation``);
- SB3 **as a user would run it** (``sb3-user``): a ``DummyVecEnv`` of the single CARL-backed
  envs;
- ctxtree (``ctxtree-f1``, optionally ``-f0``): ``build_algorithm_config(...).build_algo()``
  and ``train_policy``, its defaults; APPO is ctxtree's only (SB3 has none).

Both learners get the same inputs: SB3's observation is ``[context, state]`` with the context
standardised by the training contexts' mean and std, as ctxtree's modules do; where the zoo
normalises (``VecNormalize``) it gets the zoo's gamma. Hyperparameters are rl-zoo's for the
base env (SB3) and ctxtree's defaults, which were chosen on seeds 0-2 of the jobs' own
context draw (``bench/results/defaults_sweep_*``): this bench reports **seeds 10-14 on a
fresh context draw** (``contexts.seed`` 101, paired episode set seeded 101), disjoint from
them. Every policy plays the same paired, stratified episode set (400 episodes, greedy) on
the CARL envs.

Recorded per family and algorithm: end-to-end env steps/s of training (sampling + learning,
start-up excluded) on each side, the ratio of ctxtree's to SB3's on the identical env (the
targets: PPO >= 3x, A2C >= 2x) and on the user's env, the greedy return per seed, and the
paired difference ctxtree - SB3 (identical env) per seed with its 95% t interval over seeds
(target: not below 0, read strictly: its lower bound >= 0; ``details.verdicts`` also gives
the weaker reading, the interval not entirely below 0, which is no target); APPO's return
against ctxtree PPO's (target: within 10%). Each run is appended to
``bench/runs/<name>.jsonl`` as it ends (committed: a bench of hours spans sessions), so an
interrupted bench resumes where it stopped. Writes ``bench/results/<name>.json``.

    python bench/peer_sb3.py [--seeds 10 11 12 13 14] [--families pendulum cartpole acrobot]
                             [--algorithms ppo a2c appo] [--smoke]
"""

from __future__ import annotations

import json
import os
import statistics
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
import torch

from ctxtree.config.defaults import resolve_hyperparameters
from ctxtree.envs import env_config, make_env
from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import load_job
from ctxtree.ray_session import start_ray
from ctxtree.statistics import interval_over_seeds
from ctxtree.training.algorithm import build_algorithm_config, train_policy
from ctxtree.training.policy import GreedyPolicy
from ctxtree.training.rollout import paired_episode_set, run_episodes

from common import bench_parser, results_dir, write_result

torch.set_num_threads(1)
ROOT = Path(__file__).resolve().parents[1]
JOBS = ROOT / "jobs"
BUDGETS = {"pendulum": 200_000, "cartpole": 40_000, "acrobot": 100_000}
EPISODES = 400
SLOTS = 32
REPORTED_SEEDS = [10, 11, 12, 13, 14]
CONTEXT_SEED = 101
SPEED_TARGETS = {"ppo": 3.0, "a2c": 2.0}
APPO_WITHIN = 0.10
SB3_SIDES = ("sb3-identical", "sb3-user")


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
    """One trained policy: who, on what, how fast, how good."""

    family: str
    algorithm: str
    learner: str  # sb3-identical, sb3-user, ctxtree-f1, ctxtree-f0
    seed: int
    env_steps: int
    train_s: float
    startup_s: float
    eval_s: float
    returns: list[float]
    settings: str = ""
    """ctxtree's resolved hyperparameters and model (JSON) the run trained with; empty for
    SB3's (the zoo's, fixed here): a ctxtree run is reused only under the same settings."""

    @property
    def steps_per_s(self) -> float:
        return self.env_steps / self.train_s

    @property
    def key(self) -> tuple[str, str, str, int]:
        return (self.family, self.algorithm, self.learner, self.seed)


class Setting:
    """A family's job on the fresh context draw, its env config and paired episode set."""

    def __init__(self, family: str, *, budget: int, episodes: int) -> None:
        self.family = family
        job = load_job(JOBS / f"dummy-{family}.yaml")
        contexts = job.contexts.model_copy(update={"seed": CONTEXT_SEED})
        self.job = job.model_copy(update={"contexts": contexts})
        self.contexts = sample_contexts(self.job.contexts)
        self.cfg = env_config(
            family=self.job.env.family,
            contexts=self.contexts,
            max_episode_steps=self.job.env.max_episode_steps,
        )
        self.budget = budget
        self.episodes = paired_episode_set(
            self.contexts.ids, self.contexts.groups, episodes=episodes, seed=CONTEXT_SEED
        )

    def evaluate(self, act: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> np.ndarray:
        envs = [make_env(self.cfg) for _ in range(SLOTS)]
        return run_episodes(act, envs, self.episodes)


def run_sb3(setting: Setting, algorithm: str, side: str, seed: int) -> Run:
    """SB3 with the zoo's hyperparameters on one side (identical or user env)."""
    from stable_baselines3 import A2C, PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_env import ContextStandardiser, identical_vec_env, user_vec_env

    hyper = dict(ZOO[(algorithm, setting.family)])
    n_envs, normalize = hyper.pop("n_envs"), hyper.pop("normalize", False)
    make = identical_vec_env if side == "sb3-identical" else user_vec_env
    start = time.perf_counter()
    env = make(setting.cfg, num_envs=n_envs, seed=seed)
    if normalize:
        env = VecNormalize(env, gamma=hyper.get("gamma", 0.99))
    model = {"ppo": PPO, "a2c": A2C}[algorithm]("MlpPolicy", env, seed=seed, **hyper)
    built = time.perf_counter()
    model.learn(total_timesteps=setting.budget)
    trained = time.perf_counter()
    standardiser = ContextStandardiser(setting.contexts)

    def act(obs: np.ndarray, context: np.ndarray) -> np.ndarray:
        flat = standardiser.rows(context, obs)
        if normalize:
            flat = env.normalize_obs(flat)
        return model.predict(flat, deterministic=True)[0]

    returns = setting.evaluate(act)
    return Run(
        family=setting.family,
        algorithm=algorithm,
        learner=side,
        seed=seed,
        env_steps=int(model.num_timesteps),
        train_s=trained - built,
        startup_s=built - start,
        eval_s=time.perf_counter() - trained,
        returns=returns.tolist(),
    )


def ctxtree_settings(setting: Setting, algorithm: str) -> str:
    """The resolved settings a ctxtree run of ``algorithm`` trains with, as stable JSON."""
    training = setting.job.training.model_copy(update={"algorithm": algorithm})
    hyper = asdict(resolve_hyperparameters(training, setting.job.env.family))
    return json.dumps(
        {"hyperparameters": hyper, "model": training.model.model_dump()}, sort_keys=True
    )


def run_ctxtree(setting: Setting, algorithm: str, architecture: str, seed: int) -> Run:
    """ctxtree's policy with its defaults, trained in this process."""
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
        returns = setting.evaluate(GreedyPolicy(algo.get_module()).act)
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
        settings=ctxtree_settings(setting, algorithm),
    )


def learners_of(algorithm: str, architectures: list[str]) -> list[str]:
    """Who races on an algorithm: SB3's two sides and ctxtree's critics (APPO: ctxtree only)."""
    ours = [f"ctxtree-{a}" for a in architectures]
    return ours if algorithm == "appo" else [*SB3_SIDES, *ours]


def expected_settings(setting: Setting, algorithm: str, learner: str) -> str:
    return "" if learner in SB3_SIDES else ctxtree_settings(setting, algorithm)


def train_one(setting: Setting, algorithm: str, learner: str, seed: int) -> Run:
    if learner in SB3_SIDES:
        return run_sb3(setting, algorithm, learner, seed)
    return run_ctxtree(setting, algorithm, learner.removeprefix("ctxtree-"), seed)


class RunLog:
    """Finished runs, one JSON line each, so that an interrupted bench resumes."""

    def __init__(self, path: Path, *, budgets: dict[str, int], episodes: int) -> None:
        self.path = path
        self.stamp = {"budgets": budgets, "episodes": episodes, "context_seed": CONTEXT_SEED}
        self.runs: dict[tuple[str, str, str, int], Run] = {}
        if path.exists():
            for line in path.read_text().splitlines():
                row = json.loads(line)
                if row.pop("stamp") == self.stamp:
                    run = Run(**row)
                    self.runs[run.key] = run

    def add(self, run: Run) -> None:
        self.runs[run.key] = run
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open("a") as f:
            f.write(json.dumps(asdict(run) | {"stamp": self.stamp}) + "\n")


def _paired(mine: list[Run], other: dict[int, Run]) -> dict[str, Any]:
    """Speed ratio (median over seeds) and paired return difference, mine - other."""
    pairs = [(r, other[r.seed]) for r in mine if r.seed in other]
    diffs = [float(np.mean(np.subtract(a.returns, b.returns))) for a, b in pairs]
    mean, low, high = interval_over_seeds(diffs)
    return {
        "speed_ratio_median": statistics.median(a.steps_per_s / b.steps_per_s for a, b in pairs),
        "paired_diff_per_seed": diffs,
        "paired_diff_mean": mean,
        "paired_diff_95": [low, high],
    }


def summarise(runs: list[Run]) -> dict[str, dict[str, Any]]:
    """Per family/algorithm/learner: steps/s, start-up, return, and ctxtree against SB3."""
    out: dict[str, dict[str, Any]] = {}
    for family, algorithm in sorted({(r.family, r.algorithm) for r in runs}):
        group = [r for r in runs if (r.family, r.algorithm) == (family, algorithm)]
        row: dict[str, Any] = {}
        for learner in sorted({r.learner for r in group}):
            mine = [r for r in group if r.learner == learner]
            entry: dict[str, Any] = {
                "steps_per_s_median": statistics.median(r.steps_per_s for r in mine),
                "startup_s_median": statistics.median(r.startup_s for r in mine),
                "eval_s_median": statistics.median(r.eval_s for r in mine),
                "return_per_seed": {r.seed: float(np.mean(r.returns)) for r in mine},
                "return_mean": float(np.mean([np.mean(r.returns) for r in mine])),
            }
            for side in SB3_SIDES if learner.startswith("ctxtree") else ():
                other = {r.seed: r for r in group if r.learner == side}
                if other:
                    entry[f"vs_{side}"] = _paired(mine, other)
            row[learner] = entry
        out[f"{family}/{algorithm}"] = row
    return out


def verdicts(summary: dict[str, dict[str, Any]], families: list[str]) -> dict[str, Any]:
    """Each target of the race, met or not, with the numbers that decide it."""
    speed, returns, level, appo = {}, {}, {}, {}
    for key, row in summary.items():
        family, algorithm = key.split("/")
        f1 = row.get("ctxtree-f1")
        if f1 is None:
            continue
        if algorithm in SPEED_TARGETS and "vs_sb3-identical" in f1:
            vs = f1["vs_sb3-identical"]
            speed[key] = vs["speed_ratio_median"] >= SPEED_TARGETS[algorithm]
            low, high = vs["paired_diff_95"]
            returns[key] = bool(np.isfinite(low) and low >= 0)  # NaN (one seed): not shown
            level[key] = bool(np.isfinite(high) and high >= 0)
        if algorithm == "appo" and f"{family}/ppo" in summary:
            ppo = summary[f"{family}/ppo"]["ctxtree-f1"]["return_mean"]
            appo[key] = f1["return_mean"] >= ppo - APPO_WITHIN * abs(ppo)
    return {
        "speed": speed,
        "return_not_below_sb3": returns,
        # the weaker reading, not a target: the interval is not entirely below 0
        "return_not_significantly_below_sb3": level,
        "appo_within_10pct_of_ppo": appo,
        "all_met": all([*speed.values(), *returns.values(), *appo.values()]),
        "families": families,
    }


def main() -> None:
    parser = bench_parser(__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=REPORTED_SEEDS)
    parser.add_argument("--scale", type=float, default=1.0, help="budget multiplier")
    parser.add_argument("--families", nargs="+", default=list(BUDGETS))
    parser.add_argument("--algorithms", nargs="+", default=["ppo", "a2c", "appo"])
    parser.add_argument("--architectures", nargs="+", default=["f1"], choices=["f1", "f0"])
    parser.add_argument("--name", default="peer_sb3", help="result file bench/results/NAME.json")
    parser.add_argument(
        "--no-train", action="store_true", help="summarise the runs logged so far, train none"
    )
    args = parser.parse_args()
    episodes = EPISODES
    if args.smoke:
        args.seeds, args.scale, args.families, episodes = [10], 0.05, ["cartpole"], 8
    budgets = {f: int(BUDGETS[f] * args.scale) for f in args.families}
    settings = {f: Setting(f, budget=budgets[f], episodes=episodes) for f in args.families}
    log_dir = results_dir(smoke=True) if args.smoke else ROOT / "bench" / "runs"
    log = RunLog(log_dir / f"{args.name}.jsonl", budgets=budgets, episodes=episodes)
    if not args.no_train:
        start_ray()
    for seed in [] if args.no_train else args.seeds:
        for family, setting in settings.items():
            for algorithm in args.algorithms:
                for learner in learners_of(algorithm, args.architectures):
                    done = log.runs.get((family, algorithm, learner, seed))
                    if done and done.settings == expected_settings(setting, algorithm, learner):
                        continue
                    run = train_one(setting, algorithm, learner, seed)
                    log.add(run)
                    print(
                        f"seed {seed} {family:<9} {algorithm:<4} {run.learner:<13} "
                        f"{run.steps_per_s:7.0f} steps/s  start-up {run.startup_s:5.1f} s  "
                        f"eval {run.eval_s:5.1f} s  return {np.mean(run.returns):9.1f}",
                        flush=True,
                    )
    wanted = {
        (f, a, learner, s)
        for s in args.seeds
        for f in args.families
        for a in args.algorithms
        for learner in learners_of(a, args.architectures)
    }
    runs = [
        r
        for k, r in log.runs.items()
        if k in wanted and r.settings == expected_settings(settings[k[0]], k[1], k[2])
    ]
    summary = summarise(runs)
    verdict = verdicts(summary, args.families)
    ppo = [
        summary[f"{f}/ppo"]["ctxtree-f1"]["vs_sb3-identical"]["speed_ratio_median"]
        for f in args.families
        if "vs_sb3-identical" in summary.get(f"{f}/ppo", {}).get("ctxtree-f1", {})
    ]
    complete = len(runs) == len(wanted)
    print(json.dumps(verdict, indent=1), f"\n{len(runs)} of {len(wanted)} runs", flush=True)
    path = write_result(
        name=args.name,
        metric="ctxtree PPO (F1) env steps/s over SB3 PPO's on the identical numpy vector env, "
        "worst family (median over seeds); pass needs every target in details.verdicts",
        value=round(min(ppo), 3) if ppo else None,
        unit="x",
        target="PPO >= 3x and A2C >= 2x SB3's steps/s on the identical env; return >= SB3's "
        "(95% interval over seeds not below 0); APPO within 10% of ctxtree PPO's return",
        passed=verdict["all_met"] and complete,
        details={
            "complete": complete,
            "runs_done": f"{len(runs)} of {len(wanted)}",
            "seeds": args.seeds,
            "context_seed": CONTEXT_SEED,
            "budgets": budgets,
            "episodes": episodes,
            "verdicts": verdict,
            "summary": summary,
            "runs": [asdict(r) | {"returns": float(np.mean(r.returns))} for r in runs],
        },
        smoke=args.smoke,
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
