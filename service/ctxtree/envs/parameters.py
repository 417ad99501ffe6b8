"""The simulator parameters each env family lets a context set, with their physical bounds.

Kept free of simulator imports so that a job validates in milliseconds. A parameter a job does
not set keeps its ``default``, the simulator's own (``tests/test_envs.py`` checks the CARL
families' names, defaults and bounds against CARL's declarations).
"""

from __future__ import annotations

import math
from typing import NamedTuple

INF = math.inf


class ParamSpec(NamedTuple):
    """One settable simulator parameter: default and the closed/open bounds it must respect."""

    default: float
    low: float
    high: float
    high_open: bool = False
    """True when ``high`` itself is not allowed (fees must lie in [0, 1))."""

    def violates(self, value: float) -> bool:
        """Whether ``value`` lies outside the allowed range."""
        if value < self.low or value > self.high:
            return True
        return self.high_open and value >= self.high


# CARL classic-control context features (carl-bench 1.1.1 bounds), less the ones that are not
# physical parameters. CARLPendulum's feature named "gravity" is NOT gravity (gymnasium's
# Pendulum never reads an attribute of that name; CARL's default of 8.0 is the max speed):
# gravity is "g", so "gravity" is refused for pendulum with a pointer to "g".
PENDULUM = {
    "g": ParamSpec(10.0, 0.0, INF),
    "m": ParamSpec(1.0, 1e-6, INF),
    "l": ParamSpec(1.0, 1e-6, INF),
    "dt": ParamSpec(0.05, 0.0, INF),
    "initial_angle_max": ParamSpec(math.pi, 0.0, INF),
    "initial_velocity_max": ParamSpec(1.0, 0.0, INF),
}
CARTPOLE = {
    "gravity": ParamSpec(9.8, 0.1, INF),
    "masscart": ParamSpec(1.0, 0.1, 10.0),
    "masspole": ParamSpec(0.1, 0.01, 1.0),
    "length": ParamSpec(0.5, 0.05, 5.0),
    "force_mag": ParamSpec(10.0, 1.0, 100.0),
    "tau": ParamSpec(0.02, 0.002, 0.2),
}
ACROBOT = {
    "LINK_LENGTH_1": ParamSpec(1.0, 0.1, 10.0),
    "LINK_LENGTH_2": ParamSpec(1.0, 0.1, 10.0),
    "LINK_MASS_1": ParamSpec(1.0, 0.1, 10.0),
    "LINK_MASS_2": ParamSpec(1.0, 0.1, 10.0),
    "LINK_COM_POS_1": ParamSpec(0.5, 0.0, 1.0),
    "LINK_COM_POS_2": ParamSpec(0.5, 0.0, 1.0),
    "LINK_MOI": ParamSpec(1.0, 0.1, 10.0),
}
ASSET_ALLOCATION = {
    "initial_cash": ParamSpec(1000.0, 1e-6, INF),
    **{
        f"{side}_{i}": ParamSpec(0.01, 0.0, 1.0, high_open=True)
        for i in (1, 2, 3)
        for side in ("buy", "sell")
    },
}
# The paper's Figure 2 example: reward psi_a(s) * (w1 * c1 + w2 * c2) + noise.
TOY = {
    "c1": ParamSpec(0.0, -INF, INF),
    "c2": ParamSpec(0.0, -INF, INF),
}

FAMILY_PARAMETERS: dict[str, dict[str, ParamSpec]] = {
    "pendulum": PENDULUM,
    "cartpole": CARTPOLE,
    "acrobot": ACROBOT,
    "asset_allocation": ASSET_ALLOCATION,
    "toy": TOY,
}

MISNAMED = {("pendulum", "gravity"): "CARLPendulum's 'gravity' is not gravity; use 'g'"}
