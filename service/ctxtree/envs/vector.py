"""Vectorised contextual envs: every sub-env stepped in one numpy call, each with its own context.

A family's vector env (:class:`ContextualVectorEnv`) reproduces its single CARL env exactly:
the same per-episode context draw from the same seeded stream, the same initial-state draws
from the simulator's own stream (the base env's reset draws, then CARL's), the same dynamics
in the same floating-point types, the same time limit. Sub-env ``i`` of ``reset(seed=s)`` is
the single env reset with seed ``s + i`` (gymnasium's convention), so a vector env and a
``SyncVectorEnv`` of single envs give equal trajectories for equal actions (tested).

Autoreset is gymnasium's next-step mode by default (what RLlib's env runner expects): the
step after an episode ends resets that sub-env, returns its first observation with reward 0,
and ignores its action. ``autoreset_mode=AutoresetMode.SAME_STEP`` (what Stable-Baselines3's
VecEnv expects) resets an ended sub-env within the step that ended it and returns the new
episode's first observation, the ended one's last in ``infos["final_obs"]`` (the batch before
the resets, a dict of arrays) where ``infos["_final_obs"]`` is set.
"""

from __future__ import annotations

import abc
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ctxtree.envs.base import CONTEXT, OBS
from ctxtree.envs.contexts import ContextSet
from ctxtree.families import family_spec


class ContextualVectorEnv(VectorEnv, abc.ABC):
    """``num_envs`` copies of one family's cMDP over a :class:`ContextSet`, batched."""

    family: ClassVar[str]
    """The family's name (its spec gives parameter defaults and the episode cap)."""

    def __init__(
        self,
        *,
        contexts: ContextSet,
        num_envs: int,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode = AutoresetMode.NEXT_STEP,
    ) -> None:
        if len(contexts) == 0:
            raise ValueError("a contextual env needs at least one context")
        if autoreset_mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode {autoreset_mode}: next-step or same-step only")
        self.contexts = contexts
        self.num_envs = num_envs
        self.max_episode_steps = max_episode_steps or family_spec(self.family).episode_steps
        self.metadata = {"autoreset_mode": autoreset_mode}
        self.single_action_space = self._single_action_space()
        self.single_observation_space = gym.spaces.Dict(
            {
                OBS: self._single_state_space(),
                CONTEXT: gym.spaces.Box(
                    -np.inf, np.inf, shape=(len(contexts.feature_names),), dtype=np.float32
                ),
            }
        )
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self._ctx_rngs = [seeding.np_random()[0] for _ in range(num_envs)]
        self._sim_rngs = [seeding.np_random()[0] for _ in range(num_envs)]
        self.rows = np.zeros(num_envs, dtype=np.int64)
        self.elapsed = np.zeros(num_envs, dtype=np.int64)
        self._done = np.zeros(num_envs, dtype=bool)
        self._allocate()

    # -- what a family provides ----------------------------------------------------------
    @abc.abstractmethod
    def _single_state_space(self) -> gym.spaces.Box:
        """One sub-env's state observation space."""

    @abc.abstractmethod
    def _single_action_space(self) -> gym.spaces.Space:
        """One sub-env's action space."""

    @abc.abstractmethod
    def _allocate(self) -> None:
        """Create the arrays of every sub-env's simulator state."""

    @abc.abstractmethod
    def _reset_state(self, i: int, rng: np.random.Generator) -> None:
        """Draw sub-env ``i``'s initial simulator state (context row ``self.rows[i]``)."""

    @abc.abstractmethod
    def _dynamics(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Step every sub-env's state with its action: rewards and terminated flags."""

    @abc.abstractmethod
    def _observe(self) -> np.ndarray:
        """The float32 state observation of every sub-env."""

    # -- context parameters --------------------------------------------------------------
    def param(self, name: str, dtype: type = np.float64) -> np.ndarray:
        """Simulator parameter ``name`` of each sub-env's context (its default when unset)."""
        values = self.contexts.params.get(name)
        if values is None:
            default = family_spec(self.family).parameters[name].default
            return np.full(self.num_envs, default, dtype)
        return np.asarray(values, dtype=np.float64)[self.rows].astype(dtype)

    def _on_contexts_changed(self) -> None:
        """Called when some sub-env's context row changed (families cache parameters)."""

    # -- gymnasium VectorEnv API ---------------------------------------------------------
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        seeds = _sub_seeds(seed, self.num_envs)
        for i, s in enumerate(seeds):
            if s is not None:
                self._ctx_rngs[i] = seeding.np_random(s)[0]
                self._sim_rngs[i] = seeding.np_random(s)[0]
        for i in range(self.num_envs):
            self._reset_one(i)
        self._on_contexts_changed()
        self._done[:] = False
        return self._observation(), {}

    def _reset_one(self, i: int) -> None:
        self.rows[i] = int(self._ctx_rngs[i].integers(len(self.contexts)))
        self.elapsed[i] = 0
        self._reset_state(i, self._sim_rngs[i])

    def step(
        self, actions: Any
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        restarting = self._done.copy()
        rewards, terminated = self._dynamics(np.asarray(actions))
        self.elapsed += 1
        truncated = self.elapsed >= self.max_episode_steps  # gymnasium's TimeLimit
        if restarting.any():  # next-step autoreset: these sub-envs start a new episode
            for i in np.flatnonzero(restarting):
                self._reset_one(int(i))
            self._on_contexts_changed()
            rewards[restarting] = 0.0
            terminated[restarting] = False
            truncated[restarting] = False
        self._done = terminated | truncated
        if self.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP and self._done.any():
            return self._restart_ended(rewards, terminated, truncated)
        return self._observation(), rewards, terminated, truncated, {}

    def _restart_ended(
        self, rewards: np.ndarray, terminated: np.ndarray, truncated: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Same-step autoreset: the ended sub-envs start anew; their last observation in infos."""
        ended, final = self._done, self._observation()
        for i in np.flatnonzero(ended):
            self._reset_one(int(i))
        self._on_contexts_changed()
        self._done = np.zeros_like(ended)
        infos = {"final_obs": final, "_final_obs": ended}
        return self._observation(), rewards, terminated, truncated, infos

    def _observation(self) -> dict[str, np.ndarray]:
        return {OBS: self._observe(), CONTEXT: self.contexts.observed[self.rows]}


def _sub_seeds(seed: int | list[int | None] | None, n: int) -> list[int | None]:
    """gymnasium's vector seeding: an int seeds sub-env i with seed + i."""
    if seed is None:
        return [None] * n
    if isinstance(seed, int):
        return [seed + i for i in range(n)]
    if len(seed) != n:
        raise ValueError(f"{len(seed)} seeds for {n} sub-envs")
    return list(seed)
