"""Acrobot's numpy vector env: gymnasium's Acrobot-v1 ("book" dynamics, one RK4 step of dt)
with CARLAcrobot's reset over arrays of sub-envs, in float64 like the single env
(``tests/test_vector_envs.py``). The single env is the generic CARL adapter
(:mod:`ctxtree.families.acrobot`).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from ctxtree.envs.vector import ContextualVectorEnv

F32 = np.float32


class AcrobotVectorEnv(ContextualVectorEnv):
    """gymnasium Acrobot-v1 ("book" dynamics, one RK4 step of dt) with CARLAcrobot's reset."""

    family = "acrobot"
    DT = 0.2
    MAX_VEL_1, MAX_VEL_2 = 4 * np.pi, 9 * np.pi
    TORQUES = np.array([-1.0, 0.0, +1])
    CARL_RESET = (-0.1, 0.1)

    def _single_state_space(self) -> gym.spaces.Box:
        high = np.array([1.0, 1.0, 1.0, 1.0, self.MAX_VEL_1, self.MAX_VEL_2], dtype=np.float32)
        return gym.spaces.Box(low=-high, high=high, dtype=np.float32)

    def _single_action_space(self) -> gym.spaces.Space:
        return gym.spaces.Discrete(3)

    def _on_contexts_changed(self) -> None:
        names = ("LINK_MASS_1", "LINK_MASS_2", "LINK_LENGTH_1", "LINK_COM_POS_1")
        self._m1, self._m2, self._l1, self._lc1 = (self.param(n) for n in names)
        self._lc2, self._moi = self.param("LINK_COM_POS_2"), self.param("LINK_MOI")

    def _allocate(self) -> None:
        self.state = np.zeros((self.num_envs, 4), dtype=np.float64)

    def _reset_state(self, i: int, rng: np.random.Generator) -> None:
        rng.uniform(low=-0.1, high=0.1, size=(4,))  # gymnasium's own reset, replaced
        low, high = self.CARL_RESET
        angles = rng.uniform(low=low, high=high, size=(2,))
        velocities = rng.uniform(low=low, high=high, size=(2,))
        self.state[i] = np.concatenate([angles, velocities])

    def _dsdt(self, s: np.ndarray) -> np.ndarray:
        """gymnasium's ``_dsdt`` for every sub-env; ``s`` is N x 5 (state and torque)."""
        m1, m2, l1, lc1, lc2 = self._m1, self._m2, self._l1, self._lc1, self._lc2
        i1 = i2 = self._moi
        g = 9.8
        a, theta1, theta2, dtheta1, dtheta2 = s[:, 4], s[:, 0], s[:, 1], s[:, 2], s[:, 3]
        d1 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * np.cos(theta2)) + i1 + i2
        d2 = m2 * (lc2**2 + l1 * lc2 * np.cos(theta2)) + i2
        phi2 = m2 * lc2 * g * np.cos(theta1 + theta2 - np.pi / 2.0)
        phi1 = (
            -m2 * l1 * lc2 * dtheta2**2 * np.sin(theta2)
            - 2 * m2 * l1 * lc2 * dtheta2 * dtheta1 * np.sin(theta2)
            + (m1 * lc1 + m2 * l1) * g * np.cos(theta1 - np.pi / 2)
            + phi2
        )
        ddtheta2 = (a + d2 / d1 * phi1 - m2 * l1 * lc2 * dtheta1**2 * np.sin(theta2) - phi2) / (
            m2 * lc2**2 + i2 - d2**2 / d1
        )
        ddtheta1 = -(d2 * ddtheta2 + phi1) / d1
        return np.stack([dtheta1, dtheta2, ddtheta1, ddtheta2, np.zeros_like(a)], axis=1)

    def _dynamics(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        torque = self.TORQUES[np.asarray(actions).reshape(-1).astype(np.int64)]
        y0 = np.concatenate([self.state, torque[:, None]], axis=1)
        dt = self.DT - 0
        dt2 = dt / 2.0
        k1 = self._dsdt(y0)
        k2 = self._dsdt(y0 + dt2 * k1)
        k3 = self._dsdt(y0 + dt2 * k2)
        k4 = self._dsdt(y0 + dt * k3)
        ns = (y0 + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4))[:, :4]
        ns[:, 0] = _wrap(ns[:, 0], -np.pi, np.pi)
        ns[:, 1] = _wrap(ns[:, 1], -np.pi, np.pi)
        ns[:, 2] = np.minimum(np.maximum(ns[:, 2], -self.MAX_VEL_1), self.MAX_VEL_1)
        ns[:, 3] = np.minimum(np.maximum(ns[:, 3], -self.MAX_VEL_2), self.MAX_VEL_2)
        self.state = ns
        terminated = -np.cos(ns[:, 0]) - np.cos(ns[:, 1] + ns[:, 0]) > 1.0
        return np.where(terminated, 0.0, -1.0), terminated

    def _observe(self) -> np.ndarray:
        s = self.state
        return np.stack(
            [np.cos(s[:, 0]), np.sin(s[:, 0]), np.cos(s[:, 1]), np.sin(s[:, 1]), s[:, 2], s[:, 3]],
            axis=1,
        ).astype(F32)


def _wrap(x: np.ndarray, low: float, high: float) -> np.ndarray:
    """gymnasium's ``wrap``: subtract or add the range until inside (not a modulo)."""
    diff = high - low
    x = x.copy()
    while (above := x > high).any():
        x[above] -= diff
    while (below := x < low).any():
        x[below] += diff
    return x
