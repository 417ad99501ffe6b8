"""Acrobot's numpy vector env: gymnasium's Acrobot-v1 ("book" dynamics, one RK4 step of dt)
with CARLAcrobot's reset over arrays of sub-envs, in float64 like the single env
(``tests/test_vector_envs.py``). The single env is the generic CARL adapter
(:mod:`ctxtree.families.acrobot`).
"""

from __future__ import annotations

from typing import NamedTuple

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
        m1, m2, l1, lc1 = (self.param(n) for n in names)
        self._terms = _Terms.of(
            m1=m1,
            m2=m2,
            l1=l1,
            lc1=lc1,
            lc2=self.param("LINK_COM_POS_2"),
            moi=self.param("LINK_MOI"),
        )

    def _allocate(self) -> None:
        self.state = np.zeros((self.num_envs, 4), dtype=np.float64)

    def _reset_state(self, i: int, rng: np.random.Generator) -> None:
        rng.uniform(low=-0.1, high=0.1, size=(4,))  # gymnasium's own reset, replaced
        low, high = self.CARL_RESET
        angles = rng.uniform(low=low, high=high, size=(2,))
        velocities = rng.uniform(low=low, high=high, size=(2,))
        self.state[i] = np.concatenate([angles, velocities])

    def _dsdt(self, s: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """gymnasium's ``_dsdt`` for every sub-env (``s`` N x 4), without the torque's zero."""
        k = self._terms
        theta1, theta2, dtheta1, dtheta2 = s[:, 0], s[:, 1], s[:, 2], s[:, 3]
        cos2, sin2 = np.cos(theta2), np.sin(theta2)
        d1 = k.m1_lc1_sq + k.m2 * (k.l1_sq_lc2_sq + k.two_l1_lc2 * cos2) + k.moi + k.moi
        d2 = k.m2 * (k.lc2_sq + k.l1_lc2 * cos2) + k.moi
        phi2 = k.m2_lc2_g * np.cos(theta1 + theta2 - np.pi / 2.0)
        phi1 = (
            -k.m2_l1_lc2 * dtheta2**2 * sin2
            - k.two_m2_l1_lc2 * dtheta2 * dtheta1 * sin2
            + k.m1_lc1_m2_l1_g * np.cos(theta1 - np.pi / 2)
            + phi2
        )
        ddtheta2 = (torque + d2 / d1 * phi1 - k.m2_l1_lc2 * dtheta1**2 * sin2 - phi2) / (
            k.m2_lc2_sq_moi - d2**2 / d1
        )
        ddtheta1 = -(d2 * ddtheta2 + phi1) / d1
        return np.stack([dtheta1, dtheta2, ddtheta1, ddtheta2], axis=1)

    def _dynamics(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        torque = self.TORQUES[np.asarray(actions).reshape(-1).astype(np.int64)]
        y0 = self.state
        dt = self.DT - 0
        dt2 = dt / 2.0
        k1 = self._dsdt(y0, torque)
        k2 = self._dsdt(y0 + dt2 * k1, torque)
        k3 = self._dsdt(y0 + dt2 * k2, torque)
        k4 = self._dsdt(y0 + dt * k3, torque)
        ns = y0 + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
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


class _Terms(NamedTuple):
    """The context-constant products of gymnasium's ``_dsdt``, per sub-env.

    Each is computed as gymnasium's expression computes it (the same association order),
    so caching them per context change leaves every step bit for bit gymnasium's; the step
    then makes about half the numpy calls, which on 16 sub-envs are most of its time.
    """

    m2: np.ndarray
    moi: np.ndarray
    m1_lc1_sq: np.ndarray
    l1_sq_lc2_sq: np.ndarray
    two_l1_lc2: np.ndarray
    lc2_sq: np.ndarray
    l1_lc2: np.ndarray
    m2_lc2_g: np.ndarray
    m2_l1_lc2: np.ndarray
    two_m2_l1_lc2: np.ndarray
    m1_lc1_m2_l1_g: np.ndarray
    m2_lc2_sq_moi: np.ndarray

    @classmethod
    def of(
        cls,
        *,
        m1: np.ndarray,
        m2: np.ndarray,
        l1: np.ndarray,
        lc1: np.ndarray,
        lc2: np.ndarray,
        moi: np.ndarray,
    ) -> _Terms:
        """The terms for link masses, lengths, centre-of-mass positions and inertia."""
        g = 9.8
        return cls(
            m2=m2,
            moi=moi,
            m1_lc1_sq=m1 * lc1**2,
            l1_sq_lc2_sq=l1**2 + lc2**2,
            two_l1_lc2=2 * l1 * lc2,
            lc2_sq=lc2**2,
            l1_lc2=l1 * lc2,
            m2_lc2_g=m2 * lc2 * g,
            m2_l1_lc2=m2 * l1 * lc2,
            two_m2_l1_lc2=2 * m2 * l1 * lc2,
            m1_lc1_m2_l1_g=(m1 * lc1 + m2 * l1) * g,
            m2_lc2_sq_moi=m2 * lc2**2 + moi,
        )


def _wrap(x: np.ndarray, low: float, high: float) -> np.ndarray:
    """gymnasium's ``wrap``: subtract or add the range until inside (not a modulo)."""
    diff = high - low
    x = x.copy()
    while (above := x > high).any():
        x[above] -= diff
    while (below := x < low).any():
        x[below] += diff
    return x
