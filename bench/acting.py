"""Sampling speed of the bulk env runner: ctxtree's action draws against RLlib's classes.

Per family and algorithm (each job's defaults: its env copies and F1 module), one env runner
samples ``--steps`` env steps per repeat with exploration, alternating two acting paths in
the same process: ctxtree's (:mod:`ctxtree.training.action_draws`: only the random draw per
vector step, the chunk's log-probabilities in one call) and RLlib's (a ``TorchCategorical``
/ ``TorchDiagGaussian`` built, sampled and asked for ``logp`` per vector step, what the
runner did before). The two draw the same actions from the same seed (tests/
test_action_draws.py), so only the time differs. Headline: the smallest speed-up over the
families and algorithms (min over repeats of each, interleaved).

    python bench/acting.py [--steps 2000 --repeats 9]
    python bench/acting.py --smoke
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch
from ray.rllib.algorithms.algorithm_config import AlgorithmConfig

import ctxtree.training.env_runner as env_runner
from ctxtree.training.action_draws import log_probs, sample_actions

from family_runs import TwoPathBench, interleaved_rates


def rllib_sample(dist_cls: Any, inputs: torch.Tensor) -> torch.Tensor:
    """The draw as RLlib's ``GetActions`` connector makes it (a distribution per call)."""
    return dist_cls.from_logits(inputs).sample()


def rllib_logp(dist_cls: Any, inputs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    return dist_cls.from_logits(inputs).logp(actions)


PATHS: dict[str, tuple[Callable, Callable]] = {
    "ctxtree": (sample_actions, log_probs),
    "rllib": (rllib_sample, rllib_logp),
}


def sample_seconds(runner: Any, path: str, steps: int) -> float:
    """Seconds for one ``sample()`` of ``steps`` env steps on acting path ``path``."""
    env_runner.sample_actions, env_runner.log_probs = PATHS[path]
    try:
        start = time.perf_counter()
        runner.sample(num_timesteps=steps, explore=True)
        return time.perf_counter() - start
    finally:
        env_runner.sample_actions, env_runner.log_probs = PATHS["ctxtree"]


def measure(key: str, config: AlgorithmConfig, *, steps: int, repeats: int) -> dict[str, Any]:
    """Both paths' sampling steps/s (min and median over interleaved repeats)."""
    algo = config.build_algo()
    try:
        runner = algo.env_runner
        runner.sample(num_timesteps=steps, explore=True)  # warm-up
        return {
            "num_envs": runner.num_envs,
            **interleaved_rates(
                lambda path: steps / sample_seconds(runner, path, steps),
                ("ctxtree", "rllib"),
                repeats=repeats,
            ),
        }
    finally:
        algo.stop()


BENCH = TwoPathBench(
    name="acting",
    metric="bulk env runner's sampling steps/s with ctxtree's action draws over RLlib's "
    "distribution classes, worst family/algorithm (best repeat of each, interleaved)",
    paths=("ctxtree", "rllib"),
    measure=measure,
    steps=2000,
    repeats=9,
    smoke_repeats=2,
    steps_detail="steps_per_sample",
)

if __name__ == "__main__":
    BENCH.main(__doc__)
