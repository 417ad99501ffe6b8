"""The ``env`` section: which contextual environment family a job trains on."""

from __future__ import annotations

from pydantic import Field, field_validator

from ctxtree.config.base import StrictSection
from ctxtree.families import FAMILIES


class EnvConfig(StrictSection):
    """Which contextual environment family the job trains on."""

    family: str
    """Env family (one module each in ``ctxtree.families``): ``pendulum``, ``cartpole`` and
    ``acrobot`` (CARL), ``mountain_car_continuous`` (CARL, the worked example of adding a
    family), ``asset_allocation`` (OR-Gym) or ``toy`` (the paper's Figure 2 env)."""
    max_episode_steps: int | None = Field(default=None, ge=1, le=100_000)
    """Episode length cap; None keeps the family's own (200 Pendulum, 500 CartPole/Acrobot,
    999 Mountain Car, 10 asset allocation and toy)."""

    @field_validator("family")
    @classmethod
    def _known_family(cls, family: str) -> str:
        if family not in FAMILIES:
            raise ValueError(f"unknown env family; known: {', '.join(FAMILIES)}")
        return family
