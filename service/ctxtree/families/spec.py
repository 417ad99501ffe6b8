"""What ctxtree knows about one env family, in one record (:class:`FamilySpec`).

A spec is data: the simulator parameters a context may set (with their physical bounds), the
base env's episode cap, the observation scaling, ctxtree's hyperparameter defaults on the
family, and where its env code lives. Specs import nothing heavier than the standard library,
so a job validates in milliseconds; the env classes a spec names (``"module:Class"``) are
imported only when an env is built (:mod:`ctxtree.envs.registry`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import NamedTuple


class ParamSpec(NamedTuple):
    """One settable simulator parameter: default and the closed/open bounds it must respect."""

    default: float
    low: float
    high: float
    high_open: bool = False
    """True when ``high`` itself is not allowed (fees must lie in [0, 1))."""

    def violates(self, value: float) -> bool:
        """Whether ``value`` lies outside the allowed range."""
        if value < self.low or value > self.high:
            return True
        return self.high_open and value >= self.high


@dataclass(frozen=True)
class CarlSource:
    """A CARL env class (by its name in ``carl.envs``) and the gymnasium env it wraps."""

    carl_class: str
    gym_id: str


@dataclass(frozen=True)
class FamilySpec:
    """One env family: its parameters, env code, observation scaling and training defaults."""

    name: str
    """The name jobs use (``env.family``)."""
    summary: str
    """One line for docs and ``validate``."""
    parameters: Mapping[str, ParamSpec]
    """The simulator parameters a context may set; a parameter a job leaves unset keeps its
    default (the simulator's own)."""
    episode_steps: int
    """The base env's own episode cap (what ``env.max_episode_steps: null`` keeps)."""
    carl: CarlSource | None = None
    """The CARL env a CARL family wraps (with ``env`` None: the generic CARL adapter,
    :class:`ctxtree.envs.carl_family.CarlContextualEnv`)."""
    env: str | None = None
    """``"module:Class"`` of the single env (a :class:`ctxtree.envs.base.ContextualEnv`); None
    for a CARL family the generic adapter serves."""
    vector_env: str | None = None
    """``"module:Class"`` of the numpy vector env training uses; None: gymnasium's
    ``SyncVectorEnv`` of single envs."""
    obs_scale: tuple[float, ...] | None = None
    """Per-dimension divisors of the raw state the models apply; None: unscaled."""
    training_defaults: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    """Hyperparameter defaults on this family per algorithm (``"*"``: every algorithm), over
    the general ones in :mod:`ctxtree.config.defaults`; a job's own values win over both."""
    misnamed: Mapping[str, str] = field(default_factory=dict)
    """Parameter names refused with a pointer to the right one."""

    def obs_scale_list(self) -> list[float] | None:
        """``obs_scale`` as the models and the run record take it (JSON's list)."""
        return None if self.obs_scale is None else list(self.obs_scale)

    def __post_init__(self) -> None:
        if self.env is None and self.carl is None:
            raise ValueError(f"family {self.name!r}: a spec names its env class or a CARL env")
        unknown = set(self.training_defaults) - {"*", "ppo", "a2c", "appo"}
        if unknown:
            raise ValueError(f"family {self.name!r}: defaults for unknown algorithms {unknown}")
