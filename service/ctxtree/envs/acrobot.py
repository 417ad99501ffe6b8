"""Contextual Acrobot (CARL): link lengths, masses, centre-of-mass positions, inertia."""

from __future__ import annotations

from ctxtree.envs.carl_family import CARLAcrobot, CarlContextualEnv


class AcrobotContextEnv(CarlContextualEnv):
    """CARLAcrobot with ctxtree's context handling."""

    carl_class = CARLAcrobot
    env_id = "Acrobot-v1"
