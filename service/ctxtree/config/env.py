"""The ``env`` section: which contextual environment family a job trains on."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from ctxtree.config.base import StrictSection


class EnvConfig(StrictSection):
    """Which contextual environment family the job trains on."""

    family: Literal["pendulum", "cartpole", "acrobot", "asset_allocation", "toy"]
    """Env family: CARL Pendulum/CartPole/Acrobot, OR-Gym asset allocation, or the paper's
    Figure 2 toy env."""
    max_episode_steps: int | None = Field(default=None, ge=1, le=100_000)
    """Episode length cap; None keeps the base env's own (200 Pendulum, 500 CartPole/Acrobot)."""
