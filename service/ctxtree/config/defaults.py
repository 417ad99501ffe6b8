"""ctxtree's hyperparameter defaults per env family and algorithm, and how a job overrides them.

Most general first: every algorithm on every family, then the algorithm, then the family,
then the family and algorithm; the job's ``training.common`` and ``training.<algorithm>``
win over all of them.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from ctxtree.config.training import Hyperparameters, TrainingConfig

NO_VF_CLIP = 1e6

DEFAULTS: dict[tuple[str, str], dict[str, float]] = {
    # 16 env copies and 256-row minibatches: measured 2026-12-15 (F1, seed 0, 100-episode
    # paired evaluation; steps/s on a loaded 2-CPU machine) against 4 copies and 128 rows:
    # dummy-cartpole 40k 3198 vs 1895 steps/s, return 199.7 vs 200.0; dummy-acrobot 100k
    # 2644 vs 1327 steps/s, -129.3 vs -131.5 (seed 1: -128.5 vs -131.4). Per-call costs
    # (one forward per vector step, ~3 ms of update per minibatch) are shared by more rows.
    ("*", "*"): {
        "lr": 3e-4,
        "gamma": 0.99,
        "lambda_": 0.95,
        "train_batch_size": 2000,
        "minibatch_size": 256,
        "num_epochs": 10,
        "entropy_coeff": 0.0,
        "vf_loss_coeff": 0.5,
        "grad_clip": 0.5,
        "clip_param": 0.2,
        "vf_clip_param": NO_VF_CLIP,
        "num_envs_per_env_runner": 16,
    },
    # A2C: one gradient step per batch. 16 copies and 256-step batches at lr 2e-3 (16 steps
    # per copy) against the earlier 4 copies, 128 steps, lr 1e-3, seeds 0/1: dummy-cartpole
    # 40k 4038/5607 vs 2284/2576 steps/s, return 164.7/110.1 vs 137.6/109.2; dummy-acrobot
    # 100k -136.2/-140.6 vs -135.0/-135.2. 512-step batches at lr 3e-3 ran 1.5x faster
    # again but learned too late (cartpole 30k: 42-50 where 256 steps reached 42-123).
    ("*", "a2c"): {"lr": 2e-3, "train_batch_size": 256, "grad_clip": 10.0},
    # APPO: V-trace (lambda 1), one pass per batch; lr 2e-3 reached 60-120 at 40k steps.
    # 4 env copies as when this was measured (with 16, cartpole 40k reached 48.6).
    ("*", "appo"): {
        "lr": 2e-3,
        "lambda_": 1.0,
        "num_epochs": 1,
        "train_batch_size": 500,
        "num_envs_per_env_runner": 4,
    },
    # CartPole PPO at lr 1e-3 (rl-zoo's): 200/200 at 40k, seeds 0/1, where 3e-4 gave 200/187;
    # 512-row minibatches then 1.45x faster at 200.0/200.0/199.7 over seeds 0-2 (256 rows:
    # 200.0 x3; bench/results/defaults_sweep_cartpole_ppo.json).
    ("cartpole", "ppo"): {"lr": 1e-3, "minibatch_size": 512},
    # Acrobot PPO, 100k steps, seeds 0/1 (bench/defaults_sweep.py): 512-row minibatches at
    # lr 1e-3 ran 4670/5480 steps/s to -136.3/-130.5 (F1), where 256 rows at 3e-4 reached
    # -129.3/-128.5 at about 0.7x the speed; F0 got -200/-141 (-200/-173 with 256 rows).
    ("acrobot", "ppo"): {"minibatch_size": 512, "lr": 1e-3},
    # Pendulum, 200k steps: 16 copies with 128-row minibatches 3256 steps/s, -1007, against
    # 4 copies and 64 rows 1200 steps/s, -1040.
    ("pendulum", "*"): {"gamma": 0.95, "lambda_": 0.1, "minibatch_size": 128, "num_epochs": 6},
    # Pendulum PPO, 200k steps, seeds 0-2 of the job's own contexts (never the peer bench's
    # 10-14; bench/results/defaults_sweep_pendulum_ppo*.json): rl-zoo's gamma 0.9 and lambda
    # 0.95 with lr 1e-3 and 10 epochs of 256-row minibatches reached -972 (mean of 3) at about
    # the old speed, where gamma 0.95 / lambda 0.1 / 6 epochs of 128 rows reached -1079,
    # gamma 0.9 / lambda 0.95 alone -1014, and 128-row minibatches -968 at 0.65x the speed.
    ("pendulum", "ppo"): {
        "gamma": 0.9,
        "lambda_": 0.95,
        "lr": 1e-3,
        "num_epochs": 10,
        "minibatch_size": 256,
    },
    # A2C on Pendulum got worse with more copies and larger batches (-1683 to -1755 vs -1502).
    ("pendulum", "a2c"): {"lr": 1e-3, "train_batch_size": 128, "num_envs_per_env_runner": 4},
    # The Figure 2 toy keeps 4 copies and 128-row minibatches: its embedding tests (ARI >= 0.9
    # at 1-2k steps per node) were calibrated there; 256 rows halve its gradient steps (ARI
    # fell to 0.74 and a tree split three ways instead of two).
    ("toy", "*"): {
        "gamma": 0.9,
        "train_batch_size": 1000,
        "minibatch_size": 128,
        "num_envs_per_env_runner": 4,
    },
    ("asset_allocation", "*"): {"gamma": 1.0, "lambda_": 1.0},
}
OBS_SCALE: dict[str, list[float]] = {
    # Per-dimension divisors of the raw state (cash ~1000, prices ~10, holdings ~100).
    "asset_allocation": [1000.0, 10.0, 10.0, 10.0, 100.0, 100.0, 100.0],
}


@dataclass(frozen=True)
class ResolvedHyperparameters:
    """The hyperparameters one policy trains with (see :class:`Hyperparameters`)."""

    lr: float
    gamma: float
    lambda_: float
    train_batch_size: int
    minibatch_size: int | None
    """None: the whole batch (A2C)."""
    num_epochs: int
    entropy_coeff: float
    vf_loss_coeff: float
    grad_clip: float
    clip_param: float
    vf_clip_param: float
    num_envs_per_env_runner: int


def resolve_hyperparameters(training: TrainingConfig, family: str) -> ResolvedHyperparameters:
    """The hyperparameters ``training.algorithm`` gets on ``family``, defaults filled in."""
    algo = training.algorithm
    merged: dict[str, Any] = {}
    for key in (("*", "*"), ("*", algo), (family, "*"), (family, algo)):
        merged.update(DEFAULTS.get(key, {}))
    override: Hyperparameters = getattr(training, algo)  # a2c's has no epochs (schema)
    for section in (training.common, override):
        merged.update({k: v for k, v in section.model_dump().items() if v is not None})
    if training.num_envs_per_env_runner is not None:
        merged["num_envs_per_env_runner"] = training.num_envs_per_env_runner
    if algo == "a2c":
        merged.update(num_epochs=1, minibatch_size=None)
    ints = {"train_batch_size", "num_epochs", "minibatch_size", "num_envs_per_env_runner"}
    values = {
        f.name: (
            int(merged[f.name]) if f.name in ints and merged[f.name] is not None else merged[f.name]
        )
        for f in fields(ResolvedHyperparameters)
    }
    return ResolvedHyperparameters(**values)
