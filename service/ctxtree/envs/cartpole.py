"""CartPole's envs: CARL's, with the derived masses kept consistent, and the numpy vector env.

gymnasium's CartPole computes ``total_mass`` and ``polemass_length`` once in ``__init__``;
CARL only sets ``masspole``/``masscart``/``length``, so without the fix below a context's pole
mass would never reach the dynamics' total mass and pole-mass-length terms. The vector env
repeats gymnasium's CartPole-v1 (Euler) dynamics with CARL's reset over arrays of sub-envs,
in float64 like the single env (``tests/test_vector_envs.py``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, cast

import gymnasium as gym
import numpy as np

from ctxtree.envs.carl_family import CarlContextualEnv
from ctxtree.envs.contexts import ContextSet
from ctxtree.envs.vector import ContextualVectorEnv
from ctxtree.families.cartpole import SPEC

if TYPE_CHECKING:
    from gymnasium.envs.classic_control.cartpole import CartPoleEnv


class CartPoleContextEnv(CarlContextualEnv):
    """CARLCartPole that recomputes CartPole's derived quantities after each reset (where CARL
    applies the episode's context)."""

    def __init__(self, *, contexts: ContextSet, max_episode_steps: int | None = None) -> None:
        assert SPEC.carl is not None
        super().__init__(source=SPEC.carl, contexts=contexts, max_episode_steps=max_episode_steps)

    def _reset_base(self, row: int, seed: int | None) -> np.ndarray:
        state = super()._reset_base(row, seed)  # CARL sets masspole, masscart, length
        sim = cast("CartPoleEnv", self.simulator)
        sim.total_mass = sim.masspole + sim.masscart
        sim.polemass_length = sim.masspole * sim.length
        return state


class CartPoleVectorEnv(ContextualVectorEnv):
    """gymnasium CartPole-v1 (Euler) with CARLCartPole's reset (state in [-0.1, 0.1])."""

    family = "cartpole"
    THETA_THRESHOLD = 12 * 2 * math.pi / 360
    X_THRESHOLD = 2.4
    CARL_RESET = (-0.1, 0.1)

    def _single_state_space(self) -> gym.spaces.Box:
        high = np.array(
            [self.X_THRESHOLD * 2, np.inf, self.THETA_THRESHOLD * 2, np.inf], dtype=np.float32
        )
        return gym.spaces.Box(-high, high, dtype=np.float32)

    def _single_action_space(self) -> gym.spaces.Space:
        return gym.spaces.Discrete(2)

    def _on_contexts_changed(self) -> None:
        names = ("gravity", "masscart", "masspole", "length", "force_mag", "tau")
        self._gravity, masscart, self._masspole, self._length, self._force, self._tau = (
            self.param(n) for n in names
        )
        # ctxtree's CARL CartPole recomputes these after every context change (see cartpole.py)
        self._total_mass = self._masspole + masscart
        self._polemass_length = self._masspole * self._length

    def _allocate(self) -> None:
        self.state = np.zeros((self.num_envs, 4), dtype=np.float64)

    def _reset_state(self, i: int, rng: np.random.Generator) -> None:
        rng.uniform(low=-0.05, high=0.05, size=(4,))  # gymnasium's own reset, replaced
        self.state[i] = rng.uniform(low=self.CARL_RESET[0], high=self.CARL_RESET[1], size=(4,))

    def _dynamics(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x, x_dot, theta, theta_dot = self.state.T
        force = np.where(np.asarray(actions).reshape(-1) == 1, self._force, -self._force)
        costheta, sintheta = np.cos(theta), np.sin(theta)
        temp = (force + self._polemass_length * np.square(theta_dot) * sintheta) / self._total_mass
        thetaacc = (self._gravity * sintheta - costheta * temp) / (
            self._length * (4.0 / 3.0 - self._masspole * np.square(costheta) / self._total_mass)
        )
        xacc = temp - self._polemass_length * thetaacc * costheta / self._total_mass
        x = x + self._tau * x_dot
        x_dot = x_dot + self._tau * xacc
        theta = theta + self._tau * theta_dot
        theta_dot = theta_dot + self._tau * thetaacc
        self.state = np.stack([x, x_dot, theta, theta_dot], axis=1)
        terminated = (
            (x < -self.X_THRESHOLD)
            | (x > self.X_THRESHOLD)
            | (theta < -self.THETA_THRESHOLD)
            | (theta > self.THETA_THRESHOLD)
        )
        return np.ones(self.num_envs), terminated

    def _observe(self) -> np.ndarray:
        return self.state.astype(np.float32)
