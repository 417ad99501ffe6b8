"""A family's envs built from its spec, the env-config payload, and registration with Ray Tune.

The env classes a :class:`~ctxtree.families.FamilySpec` names are imported when an env is
built, so that importing ctxtree does not import CARL or OR-Gym. RLlib's env runners call the
registered creator with ``num_envs`` added to the env config
(``gym_env_vectorize_mode="vector_entry_point"``): a family with a numpy vector env (Pendulum,
CartPole, Acrobot) then gets it, the others a ``SyncVectorEnv`` of single envs.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import gymnasium as gym

from ctxtree.envs.base import ContextualEnv
from ctxtree.envs.contexts import ContextSet
from ctxtree.families import family_spec

if TYPE_CHECKING:
    from ctxtree.envs.vector import ContextualVectorEnv

ENV_NAME = "ctxtree-contextual"


def _load(reference: str) -> Any:
    """The object a ``"module:attribute"`` reference names."""
    module, attribute = reference.split(":")
    return getattr(importlib.import_module(module), attribute)


def vector_env_class(family: str) -> type[ContextualVectorEnv] | None:
    """The family's numpy vector env class, or None when it trains on single envs."""
    spec = family_spec(family)
    return None if spec.vector_env is None else _load(spec.vector_env)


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
    spec = family_spec(config["family"])
    contexts, steps = _contexts(config), config.get("max_episode_steps")
    if spec.env is None:  # a CARL family the generic adapter serves
        from ctxtree.envs.carl_family import CarlContextualEnv

        assert spec.carl is not None  # FamilySpec names one or the other
        return CarlContextualEnv(source=spec.carl, contexts=contexts, max_episode_steps=steps)
    env_class: type[ContextualEnv] = _load(spec.env)
    return env_class(contexts=contexts, max_episode_steps=steps)


def make_vector_env(config: Mapping[str, Any]) -> gym.vector.VectorEnv:
    """``config["num_envs"]`` copies of the env, batched (numpy where the family has it)."""
    num_envs = int(config["num_envs"])
    vector_cls = vector_env_class(config["family"])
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
