"""Contextual CartPole (CARL), with the derived masses kept consistent.

gymnasium's CartPole computes ``total_mass`` and ``polemass_length`` once in ``__init__``;
CARL only sets ``masspole``/``masscart``/``length``, so without the fix below a context's pole
mass would never reach the dynamics' total mass and pole-mass-length terms.
"""

from __future__ import annotations

from typing import cast

from gymnasium.envs.classic_control.cartpole import CartPoleEnv

from ctxtree.envs.carl_family import CARLCartPole, CarlContextualEnv


class _ConsistentCARLCartPole(CARLCartPole):
    """CARLCartPole that recomputes CartPole's derived quantities after each context update."""

    def _update_context(self) -> None:
        super()._update_context()
        sim = cast(CartPoleEnv, self.env.unwrapped)
        sim.total_mass = sim.masspole + sim.masscart
        sim.polemass_length = sim.masspole * sim.length


class CartPoleContextEnv(CarlContextualEnv):
    """CARLCartPole with ctxtree's context handling."""

    carl_class = _ConsistentCARLCartPole
    env_id = "CartPole-v1"
