"""Stable-Baselines3's two views of a ctxtree job for the peer bench: the identical numpy vector
env behind SB3's ``VecEnv`` API, and the single CARL-backed envs in a ``DummyVecEnv``.

Both give SB3 one flat observation, ``[context, state]`` (gymnasium's FlattenObservation order:
keys sorted), with the context standardised by the training contexts' mean and std: what
ctxtree's modules do to their context input, so that both learners get the same inputs.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from ctxtree.envs import CONTEXT, OBS, make_env
from ctxtree.envs.contexts import ContextSet
from ctxtree.envs.registry import vector_env_class


class ContextStandardiser:
    """``[context, state]`` rows with the context part standardised as ctxtree's modules do."""

    def __init__(self, contexts: ContextSet) -> None:
        observed = contexts.observed.astype(np.float64)
        self.mean = observed.mean(axis=0)
        self.std = np.where(observed.std(axis=0) > 0, observed.std(axis=0), 1.0)
        self.width = observed.shape[1]

    def flat(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """One flat float32 row per sub-env from a batch of Dict observations."""
        return self.rows(obs[CONTEXT], obs[OBS])

    def rows(self, context: np.ndarray, state: np.ndarray) -> np.ndarray:
        ctx = (np.asarray(context, np.float64) - self.mean) / self.std
        return np.concatenate([ctx, np.asarray(state, np.float64)], axis=1).astype(np.float32)

    def standardise(self, flat: np.ndarray) -> np.ndarray:
        """The same for rows already flattened ``[context, state]`` (raw context)."""
        return self.rows(flat[:, : self.width], flat[:, self.width :])


def _flat_space(standardiser: ContextStandardiser, state: gym.spaces.Box) -> gym.spaces.Box:
    dim = standardiser.width + int(np.prod(state.shape))
    return gym.spaces.Box(-np.inf, np.inf, shape=(dim,), dtype=np.float32)


class NumpyVecEnv(VecEnv):
    """ctxtree's numpy vector env (the one RLlib trains on) as an SB3 ``VecEnv``.

    SB3's semantics: an ended sub-env is reset within the step (the vector env's same-step
    autoreset), its last observation in ``infos[i]["terminal_observation"]`` and
    ``TimeLimit.truncated`` set where it was cut by the time limit.
    """

    def __init__(self, config: dict[str, Any], *, num_envs: int) -> None:
        contexts = ContextSet.from_payload(config["contexts"])
        vector_cls = vector_env_class(config["family"])
        if vector_cls is None:
            raise ValueError(f"family {config['family']!r} has no numpy vector env")
        self.venv = vector_cls(
            contexts=contexts,
            num_envs=num_envs,
            max_episode_steps=config.get("max_episode_steps"),
            autoreset_mode=AutoresetMode.SAME_STEP,
        )
        self.standardiser = ContextStandardiser(contexts)
        space = _flat_space(self.standardiser, self.venv.single_observation_space[OBS])
        super().__init__(num_envs, space, self.venv.single_action_space)
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        obs, _ = self.venv.reset(seed=seeds)
        self._reset_seeds()
        return self.standardiser.flat(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if dones.any():
            final = self.standardiser.flat(info["final_obs"])
            for i in np.flatnonzero(dones):
                infos[i]["terminal_observation"] = final[i]
                infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return self.standardiser.flat(obs), rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self.venv, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kw: Any) -> list:
        return [getattr(self.venv, method_name)(*args, **kw)] * len(self._indices(indices))

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices: Any) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)


class StandardisedContext(VecEnvWrapper):
    """The context part of flattened ``[context, state]`` observations standardised."""

    def __init__(self, venv: VecEnv, standardiser: ContextStandardiser) -> None:
        super().__init__(venv)
        self.standardiser = standardiser

    def reset(self) -> np.ndarray:
        return self.standardiser.standardise(self.venv.reset())

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        obs, rewards, dones, infos = self.venv.step_wait()
        for info in infos:
            if "terminal_observation" in info:
                last = info["terminal_observation"][None, :]
                info["terminal_observation"] = self.standardiser.standardise(last)[0]
        return self.standardiser.standardise(obs), rewards, dones, infos


def user_vec_env(config: dict[str, Any], *, num_envs: int, seed: int) -> VecEnv:
    """What a user would build: a ``DummyVecEnv`` of the single CARL-backed envs, flattened."""
    contexts = ContextSet.from_payload(config["contexts"])
    venv = make_vec_env(
        lambda: gym.wrappers.FlattenObservation(make_env(config)), n_envs=num_envs, seed=seed
    )
    return StandardisedContext(venv, ContextStandardiser(contexts))


def identical_vec_env(config: dict[str, Any], *, num_envs: int, seed: int) -> VecEnv:
    """The numpy vector env RLlib trains on, behind SB3's API."""
    venv = NumpyVecEnv(config, num_envs=num_envs)
    venv.seed(seed)
    return venv
