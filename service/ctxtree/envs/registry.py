"""Env families by name, the env-config payload, and registration with Ray Tune.

Families are imported lazily so that importing ctxtree does not import CARL or OR-Gym.
"""

from __future__ import annotations

import importlib
from typing import Any

from ctxtree.envs.base import ContextualEnv
from ctxtree.envs.contexts import ContextSet

ENV_NAME = "ctxtree-contextual"

FAMILIES: dict[str, str] = {
    "pendulum": "ctxtree.envs.pendulum:PendulumContextEnv",
    "cartpole": "ctxtree.envs.cartpole:CartPoleContextEnv",
    "acrobot": "ctxtree.envs.acrobot:AcrobotContextEnv",
    "asset_allocation": "ctxtree.envs.asset_allocation:AssetAllocationContextEnv",
    "toy": "ctxtree.envs.toy:ToyContextEnv",
}


def family_class(family: str) -> type[ContextualEnv]:
    """The env class of a family name."""
    if family not in FAMILIES:
        raise KeyError(f"unknown env family {family!r}; known: {', '.join(FAMILIES)}")
    module, cls = FAMILIES[family].split(":")
    return getattr(importlib.import_module(module), cls)


def env_config(
    *, family: str, contexts: ContextSet, max_episode_steps: int | None = None
) -> dict[str, Any]:
    """The RLlib ``env_config`` dict that :func:`make_env` turns back into an env."""
    return {
        "family": family,
        "contexts": contexts.to_payload(),
        "max_episode_steps": max_episode_steps,
    }


def make_env(config: dict[str, Any]) -> ContextualEnv:
    """Build a contextual env from an :func:`env_config` dict (or RLlib's EnvContext of it)."""
    contexts = config["contexts"]
    if not isinstance(contexts, ContextSet):
        contexts = ContextSet.from_payload(contexts)
    cls = family_class(config["family"])
    return cls(contexts=contexts, max_episode_steps=config.get("max_episode_steps"))


def register_envs() -> str:
    """Register the contextual env creator with Ray Tune (idempotent); returns its name."""
    from ray.tune.registry import register_env

    register_env(ENV_NAME, make_env)
    return ENV_NAME
