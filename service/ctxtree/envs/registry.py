"""Env families by name, the env-config payload, and registration with Ray Tune.

Families are imported lazily so that importing ctxtree does not import CARL or OR-Gym. RLlib's
env runners call the registered creator with ``num_envs`` added to the env config
(``gym_env_vectorize_mode="vector_entry_point"``): Pendulum, CartPole and Acrobot then get
their numpy vector env (:mod:`ctxtree.envs.classic_vector`), the other families a
``SyncVectorEnv`` of single envs.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any

import gymnasium as gym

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


def _contexts(config: Mapping[str, Any]) -> ContextSet:
    contexts = config["contexts"]
    return contexts if isinstance(contexts, ContextSet) else ContextSet.from_payload(contexts)


def make_env(config: Mapping[str, Any]) -> ContextualEnv:
    """Build a contextual env from an :func:`env_config` dict (or RLlib's EnvContext of it)."""
    cls = family_class(config["family"])
    return cls(contexts=_contexts(config), max_episode_steps=config.get("max_episode_steps"))


def make_vector_env(config: Mapping[str, Any]) -> gym.vector.VectorEnv:
    """``config["num_envs"]`` copies of the env, batched (numpy where the family has it)."""
    from ctxtree.envs.classic_vector import VECTOR_FAMILIES

    num_envs = int(config["num_envs"])
    vector_cls = VECTOR_FAMILIES.get(config["family"])
    if vector_cls is not None:
        return vector_cls(
            contexts=_contexts(config),
            num_envs=num_envs,
            max_episode_steps=config.get("max_episode_steps"),
        )
    single = {k: v for k, v in config.items() if k != "num_envs"}
    return gym.vector.SyncVectorEnv([lambda: make_env(single) for _ in range(num_envs)])


def make_env_or_vector(config: Mapping[str, Any]) -> gym.Env | gym.vector.VectorEnv:
    """RLlib's env creator: a vector env when asked for ``num_envs``, else one env."""
    return make_vector_env(config) if "num_envs" in config else make_env(config)


def register_envs() -> str:
    """Register the contextual env creator with Ray Tune (idempotent); returns its name."""
    from ray.tune.registry import register_env

    register_env(ENV_NAME, make_env_or_vector)
    return ENV_NAME
