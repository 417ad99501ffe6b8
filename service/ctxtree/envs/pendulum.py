"""Pendulum's numpy vector env: gymnasium's Pendulum-v1 dynamics (with CARLPendulum's reset)
over arrays of sub-envs, operation for operation in the same float32 types, so trajectories
match the CARL env (``tests/test_vector_envs.py``). The single env is the generic CARL adapter
(:mod:`ctxtree.families.pendulum`).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from ctxtree.envs.vector import ContextualVectorEnv
from ctxtree.families.pendulum import SPEC

F32 = np.float32


class PendulumVectorEnv(ContextualVectorEnv):
    """gymnasium Pendulum-v1 with CARLPendulum's reset (theta in [0, angle max))."""

    family = "pendulum"
    MAX_SPEED, MAX_TORQUE = 8, 2.0
    BASE_RESET_HIGH = np.array([np.pi, 1.0])  # gymnasium's own reset, drawn then replaced

    def _single_state_space(self) -> gym.spaces.Box:
        high = np.array([1.0, 1.0, self.MAX_SPEED], dtype=np.float32)
        return gym.spaces.Box(low=-high, high=high, dtype=np.float32)

    def _single_action_space(self) -> gym.spaces.Space:
        return gym.spaces.Box(-self.MAX_TORQUE, self.MAX_TORQUE, shape=(1,), dtype=np.float32)

    def _on_contexts_changed(self) -> None:
        g, m, length, dt = (self.param(n) for n in ("g", "m", "l", "dt"))
        # The single env computes these in Python floats, which then take the dtype of the
        # array they meet (NumPy 2's weak scalars): ``_as(term, like)`` does the same.
        self._gravity_term = 3 * g / (2 * length)
        self._torque_term = 3.0 / (m * length**2)
        self._dt = dt

    def _allocate(self) -> None:
        self.th = np.zeros(self.num_envs, dtype=F32)
        self.thdot = np.zeros(self.num_envs, dtype=F32)

    def _reset_state(self, i: int, rng: np.random.Generator) -> None:
        rng.uniform(low=-self.BASE_RESET_HIGH, high=self.BASE_RESET_HIGH)
        row = self.rows[i]
        theta = rng.uniform(high=self._param_at("initial_angle_max", row))
        thetadot = rng.uniform(high=self._param_at("initial_velocity_max", row))
        self.th[i], self.thdot[i] = F32(theta), F32(thetadot)

    def _param_at(self, name: str, row: int) -> float:
        values = self.contexts.params.get(name)
        if values is None:
            return SPEC.parameters[name].default
        return float(values[row])

    def _dynamics(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        th, thdot = self.th, self.thdot
        u = np.clip(actions.reshape(self.num_envs, -1), -self.MAX_TORQUE, self.MAX_TORQUE)[:, 0]
        costs = _angle_normalize(th) ** 2 + 0.1 * thdot**2 + 0.001 * (u**2)
        sin_th = np.sin(th)
        accel = _as(self._gravity_term, sin_th) * sin_th + _as(self._torque_term, u) * u
        newthdot = thdot + accel * _as(self._dt, accel)
        newthdot = np.clip(newthdot, -self.MAX_SPEED, self.MAX_SPEED)
        self.th = th + newthdot * _as(self._dt, newthdot)
        self.thdot = newthdot
        return (-costs).astype(np.float64), np.zeros(self.num_envs, dtype=bool)

    def _observe(self) -> np.ndarray:
        return np.stack([np.cos(self.th), np.sin(self.th), self.thdot], axis=1).astype(F32)


def _as(term: np.ndarray, like: np.ndarray) -> np.ndarray:
    """A per-sub-env Python-float term as it enters an operation with ``like``."""
    return term.astype(like.dtype, copy=False)


def _angle_normalize(x: np.ndarray) -> np.ndarray:
    return ((x + np.pi) % (2 * np.pi)) - np.pi
