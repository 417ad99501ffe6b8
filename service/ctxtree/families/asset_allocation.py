"""Asset allocation (OR-Gym's PortfolioOptEnv): the context sets starting cash and six fees."""

from __future__ import annotations

import math

from ctxtree.families.spec import FamilySpec, ParamSpec

SPEC = FamilySpec(
    name="asset_allocation",
    summary="OR-Gym asset allocation: three stocks and cash over 10 periods; cash and fees",
    parameters={
        "initial_cash": ParamSpec(1000.0, 1e-6, math.inf),
        **{
            f"{side}_{i}": ParamSpec(0.01, 0.0, 1.0, high_open=True)
            for i in (1, 2, 3)
            for side in ("buy", "sell")
        },
    },
    episode_steps=10,
    env="ctxtree.envs.asset_allocation:AssetAllocationContextEnv",
    # Per-dimension divisors of the raw state (cash ~1000, prices ~10, holdings ~100).
    obs_scale=(1000.0, 10.0, 10.0, 10.0, 100.0, 100.0, 100.0),
    # The reward is the final wealth at the last period: undiscounted returns.
    training_defaults={"*": {"gamma": 1.0, "lambda_": 1.0}},
)
