"""Env steps/s of each contextual env vs its plain counterpart, single and 8 vectorised copies,
and of the numpy vector env that training steps (16 copies, one numpy call per step).

Counterparts: CARL's own wrapper with the same contexts (the target: ctxtree's contextual
wrapper costs at most 15% over it), the plain gymnasium env, and for asset allocation the raw
OR-Gym env. Repeats are interleaved (every implementation once per round) and reported as
min/median of steps/s. The numpy vector envs (``ctxtree/numpy16``; asset allocation has
none and trains on a SyncVectorEnv of its single env) are what RLlib's env runner and the
peer bench's identical-env side step.

    python bench/envs.py [--steps 4000] [--repeats 5] [--smoke]
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym
import numpy as np

from ctxtree.envs import env_config, make_env
from ctxtree.envs.carl_family import carl_class, carl_contexts
from ctxtree.envs.contexts import sample_contexts
from ctxtree.envs.registry import make_vector_env, vector_env_class
from ctxtree.families import family_spec
from ctxtree.job import load_job

from common import bench_parser, min_median, write_result

JOBS = Path(__file__).resolve().parents[1] / "jobs"
CARL_JOBS = {  # the CARL families and the job whose contexts each is timed on
    "pendulum": "dummy-pendulum",
    "cartpole": "dummy-cartpole",
    "acrobot": "dummy-acrobot",
}
TARGET_OVERHEAD = 0.15
NUMPY_COPIES = 16


def _job_contexts(job: str):
    cfg = load_job(JOBS / f"{job}.yaml")
    return cfg, sample_contexts(cfg.contexts)


def makers(family: str) -> dict[str, Callable[[], gym.Env]]:
    """Env constructors to compare for one family."""
    if family == "asset_allocation":
        from or_gym.envs.finance.portfolio_opt import PortfolioOptEnv

        from ctxtree.envs.asset_allocation import PRICE_MEANS

        cfg, cs = _job_contexts("contextual-asset-allocation")

        def raw() -> gym.Env:
            return _OldGymAdapter(PortfolioOptEnv(), PRICE_MEANS)

        return {
            "ctxtree": lambda: make_env(env_config(family=family, contexts=cs)),
            "or_gym": raw,
        }
    source, job = family_spec(family).carl, CARL_JOBS[family]
    assert source is not None
    carl_cls, env_id = carl_class(source.carl_class), source.gym_id
    cfg, cs = _job_contexts(job)
    steps = cfg.env.max_episode_steps
    return {
        "ctxtree": lambda: make_env(
            env_config(family=family, contexts=cs, max_episode_steps=steps)
        ),
        "carl": lambda: carl_cls(
            env=gym.make(env_id, max_episode_steps=steps, disable_env_checker=True),
            contexts=carl_contexts(cs),
            obs_context_features=list(cs.params),
            obs_context_as_dict=False,  # CARL's dict form cannot be vectorised by gymnasium
        ),
        "gymnasium": lambda: gym.make(env_id, max_episode_steps=steps, disable_env_checker=True),
    }


class _OldGymAdapter(gym.Env):
    """The raw OR-Gym env with the same price trends, behind a minimal gymnasium facade."""

    def __init__(self, sim, means) -> None:
        self.sim = sim
        sim.asset_price_means = means
        sim.asset_price_var = np.full(means.shape, 0.5)
        self.action_space = gym.spaces.Box(-2000, 2000, shape=(3,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(0, np.inf, shape=(7,), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self.sim.seed(seed)
        return np.asarray(self.sim.reset(), dtype=np.float32), {}

    def step(self, action):
        s, r, done, _ = self.sim.step(np.clip(action, -2000, 2000))
        return np.asarray(s, dtype=np.float32), r, done, False, {}


def time_single(make: Callable[[], gym.Env], steps: int) -> float:
    """Steps/s of one env with pre-sampled random actions."""
    env = make()
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(steps)]
    start = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - start)


def time_vector(make: Callable[[], gym.Env], steps: int, copies: int = 8) -> float:
    """Env steps/s of ``copies`` envs in a SyncVectorEnv (autoreset)."""
    venv = gym.vector.SyncVectorEnv([make] * copies)
    venv.reset(seed=0)
    venv.action_space.seed(0)
    batches = [venv.action_space.sample() for _ in range(steps // copies)]
    start = time.perf_counter()
    for a in batches:
        venv.step(a)
    return len(batches) * copies / (time.perf_counter() - start)


def time_numpy(family: str, steps: int, copies: int = NUMPY_COPIES) -> float:
    """Env steps/s of the family's numpy vector env (what training steps), random actions."""
    cfg, cs = _job_contexts(CARL_JOBS[family])
    venv = make_vector_env(
        {
            **env_config(family=family, contexts=cs, max_episode_steps=cfg.env.max_episode_steps),
            "num_envs": copies,
        }
    )
    venv.reset(seed=0)
    venv.action_space.seed(0)
    batches = [venv.action_space.sample() for _ in range(max(1, steps // copies))]
    start = time.perf_counter()
    for a in batches:
        venv.step(a)
    return len(batches) * copies / (time.perf_counter() - start)


def measure(families: list[str], steps: int, repeats: int) -> dict[str, list[float]]:
    """Steps/s samples per family/implementation/mode, every one once per round."""
    samples: dict[str, list[float]] = {}
    for _ in range(repeats):
        for family in families:
            for impl, make in makers(family).items():
                for mode, timer in (("single", time_single), ("vector8", time_vector)):
                    key = f"{family}/{impl}/{mode}"
                    samples.setdefault(key, []).append(timer(make, steps))
            if vector_env_class(family) is not None:
                key = f"{family}/ctxtree/numpy{NUMPY_COPIES}"
                samples.setdefault(key, []).append(time_numpy(family, steps * 10))
    return samples


def main() -> None:
    parser = bench_parser(__doc__)
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    if args.smoke:
        args.steps, args.repeats = 200, 1
    families = ["pendulum", "cartpole", "acrobot", "asset_allocation"]
    samples = measure(families, args.steps, args.repeats)
    table = {k: min_median(v) for k, v in samples.items()}
    overhead = {}
    for family in CARL_JOBS:
        for mode in ("single", "vector8"):
            ours = table[f"{family}/ctxtree/{mode}"]["median"]
            carl = table[f"{family}/carl/{mode}"]["median"]
            overhead[f"{family}/{mode}"] = round(carl / ours - 1.0, 4)
    numpy_speedup = {
        family: round(
            table[f"{family}/ctxtree/numpy{NUMPY_COPIES}"]["median"]
            / table[f"{family}/carl/single"]["median"],
            1,
        )
        for family in CARL_JOBS
    }
    worst = max(overhead.values())
    for key, row in table.items():
        print(f"{key:<36} median {row['median']:>10.1f} steps/s   min {row['min']:>10.1f}")
    for key, value in overhead.items():
        print(f"overhead vs CARL {key:<20} {100 * value:+.1f}%")
    for family, x in numpy_speedup.items():
        print(f"numpy vector env / one CARL env, {family:<10} {x:.1f}x")
    path = write_result(
        name="envs",
        metric="worst contextual-wrapper time overhead vs CARL's own wrapper (median steps/s)",
        value=round(100 * worst, 2),
        unit="%",
        target=f"<= {100 * TARGET_OVERHEAD:.0f}%",
        passed=worst <= TARGET_OVERHEAD,
        details={
            "steps_per_repeat": args.steps,
            "repeats": args.repeats,
            "steps_per_s": table,
            "overhead_vs_carl": overhead,
            "numpy_vector_over_carl_single": numpy_speedup,
        },
        smoke=args.smoke,
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
