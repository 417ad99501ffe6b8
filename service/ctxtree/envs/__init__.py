"""Contextual envs built from a family's spec (``make_env``, ``register_envs``)."""

from ctxtree.envs.base import CONTEXT, OBS, ContextualEnv
from ctxtree.envs.registry import ENV_NAME, env_config, make_env, make_vector_env, register_envs

__all__ = [
    "CONTEXT",
    "ENV_NAME",
    "OBS",
    "ContextualEnv",
    "env_config",
    "make_env",
    "make_vector_env",
    "register_envs",
]
