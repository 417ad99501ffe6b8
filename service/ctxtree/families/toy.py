"""The paper's Figure 2 example: reward ``psi_a(s) * (0.01 * c1 + c2) + noise``."""

from __future__ import annotations

import math

from ctxtree.families.spec import FamilySpec, ParamSpec

SPEC = FamilySpec(
    name="toy",
    summary="the paper's Figure 2 contextual bandit: c2 sets the values, c1 barely does",
    parameters={
        "c1": ParamSpec(0.0, -math.inf, math.inf),
        "c2": ParamSpec(0.0, -math.inf, math.inf),
    },
    episode_steps=10,
    env="ctxtree.envs.toy:ToyContextEnv",
    training_defaults={
        # 4 copies and 128-row minibatches: its embedding tests (ARI >= 0.9 at 1-2k steps per
        # node) were calibrated there; 256 rows halve its gradient steps (ARI fell to 0.74 and
        # a tree split three ways instead of two).
        "*": {
            "gamma": 0.9,
            "train_batch_size": 1000,
            "minibatch_size": 128,
            "num_envs_per_env_runner": 4,
        },
    },
)
