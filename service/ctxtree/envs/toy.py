"""The paper's Figure 2 example: reward ``psi_a(s) * (0.01 * c1 + c2) + noise``.

A short-horizon contextual bandit: each step the state ``s = (x1, x2, t/T)`` has fresh
``x ~ U[0, 1]^2``; action ``a`` in {0, 1} earns ``psi_a(s) = x_a`` scaled by the context's
weight ``w(c) = 0.01 * c1 + c2`` plus N(0, noise) noise. The value function is therefore
proportional to w(c): c1 barely matters, a unit of c2 changes values by ~25%. K-means on the raw
contexts [-5|5, 4|5] splits by c1; an embedding that reflects values splits by c2.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ctxtree.envs.base import ContextualEnv
from ctxtree.envs.contexts import ContextSet

C1_WEIGHT = 0.01
NOISE_STD = 0.1
HORIZON = 10


class ToyContextEnv(ContextualEnv):
    """Figure 2's cMDP; simulator parameters ``c1`` and ``c2``."""

    def __init__(self, *, contexts: ContextSet, max_episode_steps: int | None = None) -> None:
        self.horizon = max_episode_steps or HORIZON
        self._t = 0
        self._x = np.zeros(2)
        self._weight = 0.0
        super().__init__(contexts=contexts, max_episode_steps=self.horizon)

    def _base_observation_space(self) -> gym.spaces.Space:
        return gym.spaces.Box(0.0, 1.0, shape=(3,), dtype=np.float32)

    def _base_action_space(self) -> gym.spaces.Space:
        return gym.spaces.Discrete(2)

    def _state(self) -> np.ndarray:
        return np.array([*self._x, self._t / self.horizon], dtype=np.float32)

    def _reset_base(self, row: int, seed: int | None) -> np.ndarray:
        params = self.contexts.params_of(row)
        self._weight = C1_WEIGHT * params.get("c1", 0.0) + params.get("c2", 0.0)
        self._t = 0
        self._x = self.np_random.uniform(0.0, 1.0, 2)
        return self._state()

    def _step_base(self, action: Any) -> tuple[np.ndarray, float, bool, bool]:
        a = int(np.asarray(action).reshape(()))
        reward = self._x[a] * self._weight + self.np_random.normal(0.0, NOISE_STD)
        self._t += 1
        self._x = self.np_random.uniform(0.0, 1.0, 2)
        return self._state(), float(reward), self._t >= self.horizon, False
