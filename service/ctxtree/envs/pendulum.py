"""Contextual Pendulum (CARL). Gravity is ``g``; CARL's feature named ``gravity`` is not."""

from __future__ import annotations

from ctxtree.envs.carl_family import CarlContextualEnv, CARLPendulum


class PendulumContextEnv(CarlContextualEnv):
    """CARLPendulum with ctxtree's context handling."""

    carl_class = CARLPendulum
    env_id = "Pendulum-v1"
