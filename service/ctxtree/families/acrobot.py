"""Acrobot (CARL's CARLAcrobot over gymnasium's Acrobot-v1).

gymnasium 1.2.2's dynamics read ``LINK_LENGTH_1``, the masses, ``LINK_COM_POS_*`` and
``LINK_MOI``; ``LINK_LENGTH_2`` is read only by ``render()`` (the effect check refuses it as an
effective feature).
"""

from __future__ import annotations

from ctxtree.families.spec import CarlSource, FamilySpec, ParamSpec

SPEC = FamilySpec(
    name="acrobot",
    summary="CARL Acrobot: swing a two-link arm up; link lengths, masses, centres of mass, inertia",
    parameters={
        "LINK_LENGTH_1": ParamSpec(1.0, 0.1, 10.0),
        "LINK_LENGTH_2": ParamSpec(1.0, 0.1, 10.0),
        "LINK_MASS_1": ParamSpec(1.0, 0.1, 10.0),
        "LINK_MASS_2": ParamSpec(1.0, 0.1, 10.0),
        "LINK_COM_POS_1": ParamSpec(0.5, 0.0, 1.0),
        "LINK_COM_POS_2": ParamSpec(0.5, 0.0, 1.0),
        "LINK_MOI": ParamSpec(1.0, 0.1, 10.0),
    },
    episode_steps=500,
    carl=CarlSource("CARLAcrobot", "Acrobot-v1"),
    vector_env="ctxtree.envs.acrobot:AcrobotVectorEnv",
    training_defaults={
        # PPO, 100k steps, seeds 0/1 (bench/defaults_sweep.py): 512-row minibatches at lr 1e-3
        # ran 4670/5480 steps/s to -136.3/-130.5 (F1), where 256 rows at 3e-4 reached
        # -129.3/-128.5 at about 0.7x the speed; F0 got -200/-141 (-200/-173 with 256 rows).
        # 4 epochs (rl-zoo's for Acrobot) against 10, seeds 0-2 of the job's own contexts
        # (never the peer bench's 10-14; bench/results/defaults_sweep_acrobot_ppo_epochs*.json):
        # -128.6 against -131.5 (mean of 3; better on each seed) at 1.67x the steps/s; 3 and 2
        # epochs ran 1.1x / 1.2x faster again but reached -132.3 / -135.1.
        "ppo": {"minibatch_size": 512, "lr": 1e-3, "num_epochs": 4},
    },
)
