"""The benches that time one algorithm per family job: its config, and the family loop.

``acting``, ``array_rollouts``, ``in_process`` and ``fused_adam`` each compare two paths of one
algorithm, per family (dummy-pendulum, dummy-cartpole, dummy-acrobot: each job's defaults, F1
module) and algorithm (PPO, A2C), on reported seed 10 (nothing is tuned on a timing run), in
interleaved blocks (:func:`interleaved_rates`); their headline is the family/algorithm with the
smallest speed-up; :class:`TwoPathBench` is their shared ``main``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from ray.rllib.algorithms.algorithm import Algorithm
from ray.rllib.algorithms.algorithm_config import AlgorithmConfig

from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import load_job
from ctxtree.ray_session import start_ray
from ctxtree.training.algorithm import build_algorithm_config, env_steps_of

from common import bench_parser, min_median, write_result

JOBS = Path(__file__).resolve().parents[1] / "jobs"
FAMILY_JOBS = {
    "pendulum": "dummy-pendulum",
    "cartpole": "dummy-cartpole",
    "acrobot": "dummy-acrobot",
}
ALGORITHMS = ("ppo", "a2c")
SEED = 10


def family_algorithm_config(family: str, algorithm: str) -> AlgorithmConfig:
    """The RLlib config of ``family``'s job (its contexts, F1) trained by ``algorithm``."""
    job = load_job(JOBS / f"{FAMILY_JOBS[family]}.yaml")
    contexts = sample_contexts(job.contexts)
    return build_algorithm_config(job=job, contexts=contexts, algorithm=algorithm, seed=SEED)


def train_steps_per_s(algo: Algorithm, steps: int) -> float:
    """Env steps/s of training iterations (sampling and update) until ``steps`` env steps;
    a first iteration is not timed."""
    begin = env_steps_of(algo.train())
    start, sampled = time.perf_counter(), begin
    while sampled - begin < steps:
        sampled = env_steps_of(algo.train())
    return (sampled - begin) / (time.perf_counter() - start)


def interleaved_rates(
    block: Callable[[str], float], paths: tuple[str, str], *, repeats: int
) -> dict[str, Any]:
    """``block(path)``'s steps/s for each path in turn, ``repeats`` rounds (so the machine's
    drift meets both paths alike): min and median per path, and ``speedup_best``, the first
    path's best block over the second's."""
    rates: dict[str, list[float]] = {path: [] for path in paths}
    for _ in range(repeats):
        for path in paths:
            rates[path].append(block(path))
    first, second = paths
    return {
        "steps_per_s": {path: min_median(r) for path, r in rates.items()},
        "speedup_best": max(rates[first]) / max(rates[second]),
    }


class FamilyResults(NamedTuple):
    """One measurement per ``family/algorithm`` key, and the key with the smallest speed-up."""

    results: dict[str, dict[str, Any]]
    worst: str


def per_family_algorithm(
    measure: Callable[[str, AlgorithmConfig], dict[str, Any]], *, smoke: bool
) -> FamilyResults:
    """``measure(key, config)`` for every family and algorithm (CartPole only in a smoke run).

    Each measurement is a dict with ``"speedup_best"``; the smallest one is the headline.
    """
    families = ["cartpole"] if smoke else list(FAMILY_JOBS)
    start_ray()
    results = {
        f"{family}/{algorithm}": measure(
            f"{family}/{algorithm}", family_algorithm_config(family, algorithm)
        )
        for family in families
        for algorithm in ALGORITHMS
    }
    return FamilyResults(results, min(results, key=lambda k: results[k]["speedup_best"]))


@dataclass(frozen=True, kw_only=True)
class TwoPathBench:
    """One bench comparing two paths per family/algorithm: its record and its defaults."""

    name: str
    """The result's name (``bench/results/<name>.json``)."""
    metric: str
    """What the headline speed-up measures."""
    paths: tuple[str, str]
    """The two paths' names in ``measure``'s ``steps_per_s``: the faster-hoped one first."""
    measure: Callable[..., dict[str, Any]]
    """``measure(key, config, *, steps, repeats)``: ``num_envs``, ``steps_per_s`` per path
    (min and median) and ``speedup_best``."""
    steps: int
    """Default env steps per timed block (``--steps``)."""
    repeats: int
    """Default blocks per path (``--repeats``)."""
    smoke_repeats: int = 1
    """Blocks per path in a smoke run (of 200 env steps)."""
    steps_detail: str = "steps_per_block"
    """The details' key for the block size."""

    def main(self, doc: str | None) -> None:
        """Parse ``--steps/--repeats/--smoke``, measure every family/algorithm, print one
        line each and write the record (headline: the smallest speed-up)."""
        parser = bench_parser(doc)
        parser.add_argument("--steps", type=int, default=self.steps, help="env steps per block")
        parser.add_argument("--repeats", type=int, default=self.repeats)
        args = parser.parse_args()
        steps, repeats = (200, self.smoke_repeats) if args.smoke else (args.steps, args.repeats)
        results, worst = per_family_algorithm(
            lambda key, config: self.measure(key, config, steps=steps, repeats=repeats),
            smoke=args.smoke,
        )
        first, second = self.paths
        for key, r in results.items():
            rates = r["steps_per_s"]
            print(
                f"{key:14s} {r['num_envs']:2d} envs: {first} {rates[first]['median']:8.0f} "
                f"{second} {rates[second]['median']:8.0f} steps/s (median); "
                f"best x{r['speedup_best']:.2f}"
            )
        write_result(
            name=self.name,
            metric=self.metric,
            value=round(results[worst]["speedup_best"], 3),
            unit="x",
            target=None,
            passed=None,
            details={self.steps_detail: steps, "repeats": repeats, "worst": worst, **results},
            smoke=args.smoke,
        )
