"""Training speed of ctxtree's PPO and A2C (runner acting with the learner's module, metrics
reduced once per iteration) against RLlib's PPO class (the runner's own copy, weights synced
and metrics reduced after every update).

Per family and algorithm (each job's defaults, F1 module, seed 10), two algorithms of the same
config are built in one process, the same but for the algorithm class
(:mod:`ctxtree.models.in_process`: no weight copies, an iteration's updates in one training
step with one reduction of the metrics, the result's config dict converted once), and train
in alternating blocks of ``--steps`` env steps. Both train the same weights, tensor for
tensor (tests/test_in_process.py), so only the time differs. Headline: the smallest
speed-up (best block of each, interleaved) over the families and algorithms.

    python bench/in_process.py [--steps 8000 --repeats 5]
    python bench/in_process.py --smoke
"""

from __future__ import annotations

import os
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

from ray.rllib.algorithms.algorithm_config import AlgorithmConfig
from ray.rllib.algorithms.ppo import PPO as RLlibPPO

from ctxtree.models.in_process import InProcessAlgorithm, LearnerModuleRunners

from family_runs import TwoPathBench, interleaved_rates, train_steps_per_s

PATHS = ("shared", "copies")


def measure(key: str, config: AlgorithmConfig, *, steps: int, repeats: int) -> dict[str, Any]:
    """Both classes' training steps/s (min and median over interleaved blocks)."""
    if not issubclass(config.algo_class, InProcessAlgorithm):
        raise ValueError(f"{key}: {config.algo_class} does not share the learner's module")
    copies = config.copy(copy_frozen=False)
    copies.algo_class = RLlibPPO
    algos = {"shared": config.build_algo(), "copies": copies.build_algo()}
    try:
        if not isinstance(algos["shared"].env_runner_group, LearnerModuleRunners):
            raise RuntimeError(f"{key}: the runner does not share the learner's module")
        return {
            "num_envs": algos["shared"].env_runner.num_envs,
            **interleaved_rates(
                lambda path: train_steps_per_s(algos[path], steps), PATHS, repeats=repeats
            ),
        }
    finally:
        for algo in algos.values():
            algo.stop()


BENCH = TwoPathBench(
    name="in_process",
    metric="PPO/A2C training env steps/s with the runner acting with the learner's module "
    "over RLlib's weight copies, worst family/algorithm (best block of each, interleaved)",
    paths=PATHS,
    measure=measure,
    steps=8000,
    repeats=5,
)

if __name__ == "__main__":
    BENCH.main(__doc__)
