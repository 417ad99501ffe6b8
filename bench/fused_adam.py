"""PPO and A2C training speed with torch's fused Adam against the foreach Adam ctxtree builds.

Per family and algorithm (each job's defaults, F1 module, seed 10), one algorithm trains
``--steps`` env steps per block, alternating the learner's Adam between two implementations
of the same update in the same process: ``foreach=True`` (what ctxtree's learners build,
:mod:`ctxtree.models.learners`) and ``fused=True`` (one fused kernel per tensor, also on
CPU: the alternative, not built). Adam reads both flags from its parameter group on every
step and keeps the same state either way, so a block switches only the kernels; the two
round differently in the last bit, so the blocks train slightly different weights, not a
different update. Headline: the smallest speed-up of fused over foreach (best block of
each, interleaved) over the families and algorithms.

    python bench/fused_adam.py [--steps 8000 --repeats 5]
    python bench/fused_adam.py --smoke
"""

from __future__ import annotations

import os
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch
from ray.rllib.algorithms.algorithm import Algorithm
from ray.rllib.algorithms.algorithm_config import AlgorithmConfig

from ctxtree.training.algorithm import learner_group_of

from family_runs import TwoPathBench, interleaved_rates, train_steps_per_s

PATHS = ("fused", "foreach")


def adam_groups(algo: Algorithm) -> list[dict[str, Any]]:
    """The parameter groups of the local learner's optimizers (all Adam)."""
    learner = next(r.get() for r in learner_group_of(algo).foreach_learner(lambda x: x))
    modules = learner.module.keys()  # a MultiRLModule iterates over its modules, not their ids
    optimizers = [opt for m in modules for _, opt in learner.get_optimizers_for_module(m)]
    if not optimizers or not all(isinstance(opt, torch.optim.Adam) for opt in optimizers):
        raise RuntimeError(f"the learner's optimizers are not Adam: {optimizers}")
    return [group for opt in optimizers for group in opt.param_groups]


def block_steps_per_s(algo: Algorithm, path: str, steps: int) -> float:
    """Training env steps/s over ``steps`` env steps with Adam's ``path`` implementation."""
    groups = adam_groups(algo)
    for group in groups:
        group["fused"], group["foreach"] = path == "fused", path == "foreach"
    try:
        return train_steps_per_s(algo, steps)
    finally:
        for group in groups:
            group["fused"], group["foreach"] = None, True


def measure(key: str, config: AlgorithmConfig, *, steps: int, repeats: int) -> dict[str, Any]:
    """Both implementations' training steps/s (min and median over interleaved blocks)."""
    if config.num_learners:
        raise ValueError(f"{key}: the bench needs the local learner")
    algo = config.build_algo()
    try:
        if not all(group["foreach"] for group in adam_groups(algo)):
            raise ValueError(f"{key}: the learner's Adam is not the foreach one")
        return {
            "num_envs": algo.env_runner.num_envs,
            **interleaved_rates(
                lambda path: block_steps_per_s(algo, path, steps), PATHS, repeats=repeats
            ),
        }
    finally:
        algo.stop()


BENCH = TwoPathBench(
    name="fused_adam",
    metric="PPO/A2C training env steps/s with torch's fused Adam over its foreach Adam, "
    "worst family/algorithm (best block of each, interleaved)",
    paths=PATHS,
    measure=measure,
    steps=8000,
    repeats=5,
)

if __name__ == "__main__":
    BENCH.main(__doc__)
