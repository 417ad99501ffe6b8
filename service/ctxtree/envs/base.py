"""The shared Dict-observation cMDP: one context per episode, observed as a vector.

Every env family subclasses :class:`ContextualEnv` and only says how to build its simulator,
apply a context's simulator parameters, reset and step. The observation is always
``{"obs": <base env state>, "context": <observed context vector, float32>}``, and ``info``
carries ``context_id`` (the id in the job's context table, also for subsets of it).
"""

from __future__ import annotations

import abc
from typing import Any

import gymnasium as gym
import numpy as np

from ctxtree.envs.contexts import ContextSet

OBS = "obs"
CONTEXT = "context"


class ContextualEnv(gym.Env, abc.ABC):
    """A cMDP over a :class:`ContextSet`; contexts are drawn at random per episode.

    The draw uses the env's own ``np_random`` (seeded by ``reset(seed=...)``), so vectorised
    copies with different seeds do not move in lockstep. ``reset(options={"context_id": k})``
    pins the next episode to context ``k`` (used by evaluation).
    """

    metadata = {"render_modes": []}  # noqa: RUF012 (gymnasium's own class attribute)

    def __init__(self, *, contexts: ContextSet, max_episode_steps: int | None = None) -> None:
        if len(contexts) == 0:
            raise ValueError("a contextual env needs at least one context")
        self.contexts = contexts
        self.max_episode_steps = max_episode_steps
        self._row_of = {int(c): i for i, c in enumerate(contexts.ids)}
        self._row = 0
        self.action_space = self._base_action_space()
        self.observation_space = gym.spaces.Dict(
            {
                OBS: self._base_observation_space(),
                CONTEXT: gym.spaces.Box(
                    -np.inf, np.inf, shape=(len(contexts.feature_names),), dtype=np.float32
                ),
            }
        )

    # -- what a family provides ----------------------------------------------------------
    @abc.abstractmethod
    def _base_observation_space(self) -> gym.spaces.Space:
        """Observation space of the base simulator's state."""

    @abc.abstractmethod
    def _base_action_space(self) -> gym.spaces.Space:
        """Action space of the base simulator."""

    @abc.abstractmethod
    def _reset_base(self, row: int, seed: int | None) -> np.ndarray:
        """Apply the simulator parameters of context row ``row`` and reset; return the state."""

    @abc.abstractmethod
    def _step_base(self, action: Any) -> tuple[np.ndarray, float, bool, bool]:
        """Step the simulator: state, reward, terminated, truncated."""

    # -- gymnasium API -------------------------------------------------------------------
    @property
    def context_id(self) -> int:
        """Id of the current episode's context."""
        return int(self.contexts.ids[self._row])

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        pinned = (options or {}).get("context_id")
        if pinned is not None:
            if int(pinned) not in self._row_of:
                raise KeyError(f"context_id {pinned} is not in this env's context set")
            self._row = self._row_of[int(pinned)]
        else:
            self._row = int(self.np_random.integers(len(self.contexts)))
        state = self._reset_base(self._row, seed)
        return self._observe(state), {"context_id": self.context_id}

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict]:
        state, reward, terminated, truncated = self._step_base(action)
        info = {"context_id": self.context_id}
        return self._observe(state), float(reward), terminated, truncated, info

    def _observe(self, state: np.ndarray) -> dict[str, np.ndarray]:
        return {
            OBS: np.asarray(state, dtype=np.float32),
            CONTEXT: self.contexts.observed[self._row],
        }
