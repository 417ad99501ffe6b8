"""Continuous Mountain Car (CARL's CARLMountainCarContinuous): the worked example of a family
added in one file (docs/contributing.md, "Adding an env family").

The generic CARL adapter serves it (no env code of its own) and it trains on gymnasium's
``SyncVectorEnv`` of single envs; it has no tuned defaults and no benchmark.
"""

from __future__ import annotations

import math

from ctxtree.families.spec import CarlSource, FamilySpec, ParamSpec

INF = math.inf

SPEC = FamilySpec(
    name="mountain_car_continuous",
    summary="CARL continuous Mountain Car: drive up a hill; engine power, speed cap, goal",
    # carl-bench 1.1.1's declarations (tests/test_envs.py checks them against CARL).
    parameters={
        "min_position": ParamSpec(-1.2, -INF, INF),
        "max_position": ParamSpec(0.6, -INF, INF),
        "max_speed": ParamSpec(0.07, 0.0, INF),
        "goal_position": ParamSpec(0.5, -INF, INF),
        "goal_velocity": ParamSpec(0.0, -INF, INF),
        "power": ParamSpec(0.0015, -INF, INF),
        "min_position_start": ParamSpec(-0.6, -INF, INF),
        "max_position_start": ParamSpec(-0.4, -INF, INF),
        "min_velocity_start": ParamSpec(0.0, -INF, INF),
        "max_velocity_start": ParamSpec(0.0, -INF, INF),
    },
    episode_steps=999,
    carl=CarlSource("CARLMountainCarContinuous", "MountainCarContinuous-v0"),
)
