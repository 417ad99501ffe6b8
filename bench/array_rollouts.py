"""Training speed of PPO and A2C with the array rollouts against RLlib's episodes path.

Per family and algorithm (each job's defaults, F1 module, seed 10), one algorithm trains
``--steps`` env steps per block, alternating two paths in the same process: the env runner
hands the learner :class:`~ctxtree.models.array_rollout.ArrayRollout` arrays and the learner
builds its batch from them (``takes_array_rollouts``), or the runner cuts episodes and RLlib's
learner connector builds the batch (what ctxtree did before). Both build the same batch bit
for bit (tests/test_array_rollout.py), so only the time differs. Headline: the smallest
speed-up (best block of each path, interleaved) over the families and algorithms.

    python bench/array_rollouts.py [--steps 8000 --repeats 5]
    python bench/array_rollouts.py --smoke
"""

from __future__ import annotations

import os
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

from ray.rllib.algorithms.algorithm import Algorithm
from ray.rllib.algorithms.algorithm_config import AlgorithmConfig

from family_runs import TwoPathBench, interleaved_rates, train_steps_per_s

PATHS = ("arrays", "episodes")


def block_steps_per_s(algo: Algorithm, path: str, steps: int) -> float:
    """Training env steps/s over ``steps`` env steps on ``path``: the learner class says
    whether it takes arrays, read per ``sample()``."""
    learner_class = algo.config.learner_class
    learner_class.takes_array_rollouts = path == "arrays"
    try:
        if algo.env_runner._array_rollouts != (path == "arrays"):
            raise RuntimeError(f"the env runner does not follow the learner to {path}")
        return train_steps_per_s(algo, steps)
    finally:
        learner_class.takes_array_rollouts = True


def measure(key: str, config: AlgorithmConfig, *, steps: int, repeats: int) -> dict[str, Any]:
    """Both paths' training steps/s (min and median over interleaved blocks)."""
    if config.num_env_runners or config.num_learners:
        raise ValueError(f"{key}: the bench needs the local runner and learner")
    if not getattr(config.learner_class, "takes_array_rollouts", False):
        raise ValueError(f"{key}: {config.learner_class} takes no arrays")
    algo = config.build_algo()
    try:
        return {
            "num_envs": algo.env_runner.num_envs,
            **interleaved_rates(
                lambda path: block_steps_per_s(algo, path, steps), PATHS, repeats=repeats
            ),
        }
    finally:
        algo.stop()


BENCH = TwoPathBench(
    name="array_rollouts",
    metric="PPO/A2C training env steps/s with the array rollouts over RLlib's episodes "
    "and learner connector, worst family/algorithm (best block of each, interleaved)",
    paths=PATHS,
    measure=measure,
    steps=8000,
    repeats=5,
)

if __name__ == "__main__":
    BENCH.main(__doc__)
