"""Pendulum, CartPole and Acrobot as :class:`ContextualVectorEnv`: gymnasium's dynamics (with
CARL's resets) written once over arrays of sub-envs.

Each family repeats its single env's arithmetic operation for operation, in the same
floating-point types (Pendulum's state is float32 after CARL's reset, CartPole's and
Acrobot's float64), so trajectories match the CARL envs (``tests/test_vector_envs.py``).
Nothing here imports CARL or gymnasium's classic-control modules: a vector env costs no
simulator start-up.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

from ctxtree.envs.vector import ContextualVectorEnv

F32 = np.float32


class PendulumVectorEnv(ContextualVectorEnv):
    """gymnasium Pendulum-v1 with CARLPendulum's reset (theta in [0, angle max))."""

    family = "pendulum"
    default_max_episode_steps = 200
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
            return PENDULUM_DEFAULTS[name]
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


# CARL's own defaults where they differ from the rounded ones in ctxtree.envs.parameters.
PENDULUM_DEFAULTS = {"initial_angle_max": 3.1415926535898, "initial_velocity_max": 1.0}


class CartPoleVectorEnv(ContextualVectorEnv):
    """gymnasium CartPole-v1 (Euler) with CARLCartPole's reset (state in [-0.1, 0.1])."""

    family = "cartpole"
    default_max_episode_steps = 500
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
        return self.state.astype(F32)


class AcrobotVectorEnv(ContextualVectorEnv):
    """gymnasium Acrobot-v1 ("book" dynamics, one RK4 step of dt) with CARLAcrobot's reset."""

    family = "acrobot"
    default_max_episode_steps = 500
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


VECTOR_FAMILIES: dict[str, type[ContextualVectorEnv]] = {
    "pendulum": PendulumVectorEnv,
    "cartpole": CartPoleVectorEnv,
    "acrobot": AcrobotVectorEnv,
}
