"""CartPole (CARL's CARLCartPole over gymnasium's CartPole-v1), derived masses kept consistent.

gymnasium's CartPole computes ``total_mass`` and ``polemass_length`` once in ``__init__``; CARL
only sets ``masspole``/``masscart``/``length``, so ctxtree's env recomputes them after every
context change (:mod:`ctxtree.envs.cartpole`).
"""

from __future__ import annotations

import math

from ctxtree.families.spec import CarlSource, FamilySpec, ParamSpec

SPEC = FamilySpec(
    name="cartpole",
    summary="CARL CartPole: balance a pole on a cart; gravity, masses, pole length, force, tau",
    parameters={
        "gravity": ParamSpec(9.8, 0.1, math.inf),
        "masscart": ParamSpec(1.0, 0.1, 10.0),
        "masspole": ParamSpec(0.1, 0.01, 1.0),
        "length": ParamSpec(0.5, 0.05, 5.0),
        "force_mag": ParamSpec(10.0, 1.0, 100.0),
        "tau": ParamSpec(0.02, 0.002, 0.2),
    },
    episode_steps=500,
    carl=CarlSource("CARLCartPole", "CartPole-v1"),
    env="ctxtree.envs.cartpole:CartPoleContextEnv",
    vector_env="ctxtree.envs.cartpole:CartPoleVectorEnv",
    training_defaults={
        # PPO at lr 1e-3 (rl-zoo's): 200/200 at 40k, seeds 0/1, where 3e-4 gave 200/187;
        # 512-row minibatches then 1.45x faster at 200.0/200.0/199.7 over seeds 0-2 (256 rows:
        # 200.0 x3; bench/results/defaults_sweep_cartpole_ppo.json). Fewer epochs learn too
        # late: 4 / 6 ran 1.5x / 1.2x faster to 174.5 / 198.1 against 199.3 (seeds 0-2;
        # defaults_sweep_cartpole_ppo_epochs.json), so 10 stay.
        "ppo": {"lr": 1e-3, "minibatch_size": 512},
        # APPO, 40k, sweep seeds 0-4 (defaults_sweep_cartpole_appo_epochs_seeds04.json): 4
        # passes per batch draw reached 184.8 against 135.1 for one (2: 165.3, 8: 183.6 at
        # 0.7x the speed). APPO's circular buffer reuses a batch as often as the learner
        # thread gets to it, so its returns also move with the machine's timing.
        "appo": {"num_epochs": 4},
    },
)
