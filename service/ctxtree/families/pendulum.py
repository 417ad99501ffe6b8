"""Pendulum (CARL's CARLPendulum over gymnasium's Pendulum-v1). Gravity is ``g``.

CARLPendulum's feature named ``gravity`` is NOT gravity: gymnasium's Pendulum never reads an
attribute of that name (CARL's default of 8.0 is the max speed), so it is refused with a
pointer to ``g``.
"""

from __future__ import annotations

import math

from ctxtree.families.spec import CarlSource, FamilySpec, ParamSpec

INF = math.inf

SPEC = FamilySpec(
    name="pendulum",
    summary="CARL Pendulum: swing up and balance; gravity g, mass m, length l, time step dt",
    # carl-bench 1.1.1's bounds and defaults (tests/test_envs.py checks them against CARL).
    parameters={
        "g": ParamSpec(10.0, 0.0, INF),
        "m": ParamSpec(1.0, 1e-6, INF),
        "l": ParamSpec(1.0, 1e-6, INF),
        "dt": ParamSpec(0.05, 0.0, INF),
        "initial_angle_max": ParamSpec(3.1415926535898, 0.0, INF),
        "initial_velocity_max": ParamSpec(1.0, 0.0, INF),
    },
    misnamed={"gravity": "CARLPendulum's 'gravity' is not gravity; use 'g'"},
    episode_steps=200,
    carl=CarlSource("CARLPendulum", "Pendulum-v1"),
    vector_env="ctxtree.envs.pendulum:PendulumVectorEnv",
    training_defaults={
        # 200k steps: 16 copies with 128-row minibatches 3256 steps/s, -1007, against 4 copies
        # and 64 rows 1200 steps/s, -1040.
        "*": {"gamma": 0.95, "lambda_": 0.1, "minibatch_size": 128, "num_epochs": 6},
        # PPO, 200k steps, seeds 0-2 of the job's own contexts (never the peer bench's 10-14;
        # bench/results/defaults_sweep_pendulum_ppo*.json): rl-zoo's gamma 0.9 and lambda 0.95
        # with lr 1e-3 and 10 epochs of 256-row minibatches reached -972 (mean of 3) at about
        # the old speed, where gamma 0.95 / lambda 0.1 / 6 epochs of 128 rows reached -1079,
        # gamma 0.9 / lambda 0.95 alone -1014, and 128-row minibatches -968 at 0.65x the speed.
        # Fewer epochs, seeds 0-2 (defaults_sweep_pendulum_ppo_epochs.json): 5 ran 1.56x faster
        # to -982.6 against -976.7 (seed 2: -991.8 vs -974.9), 3 ran 2.0x to -1001.2; 10 stay.
        "ppo": {
            "gamma": 0.9,
            "lambda_": 0.95,
            "lr": 1e-3,
            "num_epochs": 10,
            "minibatch_size": 256,
        },
        # A2C, 200k steps, sweep seeds 0-4 of the job's own contexts
        # (bench/results/defaults_sweep_pendulum_a2c.json): rl-zoo's gamma 0.9 and lambda 0.9
        # with advantages as computed (not standardised, as SB3's A2C) on 16 copies of 16
        # steps reached -1460 at 2.2x the steps/s, where gamma 0.95 / lambda 0.1 with
        # standardised advantages on 4 copies of 32 steps reached -1550 (under those, more
        # copies and larger batches had been worse: -1683 to -1755 vs -1502).
        "a2c": {
            "lr": 1e-3,
            "gamma": 0.9,
            "lambda_": 0.9,
            "standardize_advantages": False,
            "train_batch_size": 256,
            "num_envs_per_env_runner": 16,
        },
        # APPO, 200k steps, seeds 0-1 of the job's own contexts
        # (bench/results/defaults_sweep_pendulum_appo_g09.json): PPO's gamma 0.9, lambda 0.95
        # and lr 1e-3 reached -1226 (-1179, -1273) where gamma 0.95 / lambda 0.1 / lr 2e-3
        # reached -1389 (-1206, -1573); 2000-step batches on 16 copies ran 3.4x faster but
        # reached -1528 (one gradient step per pass, as APPO's minibatches were then).
        # PPO's minibatches on them, seeds 0-2 (defaults_sweep_pendulum_appo_minibatches*.json):
        # 10 epochs of 250-row minibatches (whole 125-step fragments) reached -1126 against
        # -1370 for 6 whole-batch steps per 500-step batch, and with V-trace's lambda 1
        # -1003.7 (-1000.6, -1004.2, -1006.3; 128 rows: -1043.1).
        "appo": {
            "gamma": 0.9,
            "lambda_": 1.0,
            "lr": 1e-3,
            "num_epochs": 10,
            "train_batch_size": 2000,
            "minibatch_size": 256,
            "num_envs_per_env_runner": 16,
        },
    },
)
