"""ctxtree's general hyperparameter defaults per algorithm, and how a family and a job
override them.

Most general first: every algorithm (``DEFAULTS["*"]``), then the algorithm, then the
family's defaults for every algorithm and for this one (its
:attr:`~ctxtree.families.FamilySpec.training_defaults`); the job's ``training.common`` and
``training.<algorithm>`` win over all of them.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from ctxtree.config.training import Hyperparameters, TrainingConfig
from ctxtree.families import family_spec

NO_VF_CLIP = 1e6

DEFAULTS: dict[str, dict[str, float | None]] = {
    # 16 env copies and 256-row minibatches: measured 2026-12-15 (F1, seed 0, 100-episode
    # paired evaluation; steps/s on a loaded 2-CPU machine) against 4 copies and 128 rows:
    # dummy-cartpole 40k 3198 vs 1895 steps/s, return 199.7 vs 200.0; dummy-acrobot 100k
    # 2644 vs 1327 steps/s, -129.3 vs -131.5 (seed 1: -128.5 vs -131.4). Per-call costs
    # (one forward per vector step, ~3 ms of update per minibatch) are shared by more rows.
    "*": {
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
    # lambda 1 (n-step returns, SB3's A2C default) against 0.95, sweep seeds 0-4 of the jobs'
    # own contexts (bench/results/defaults_sweep_*_a2c_lambda.json): dummy-cartpole 40k
    # 150.5 vs 116.0, dummy-acrobot 100k (seeds 0-2) -132.3 vs -142.6 (a probe on
    # contextual-asset-allocation, 40,960 steps, seeds 0-2, returned the same to the decimal;
    # no result file: the sweep bench runs the dummy-<family> jobs).
    "a2c": {
        "lr": 2e-3,
        "lambda_": 1.0,
        "train_batch_size": 256,
        "grad_clip": 10.0,
        "standardize_advantages": True,
    },
    # APPO: V-trace (lambda 1), one pass per batch; lr 2e-3 reached 60-120 at 40k steps.
    # 4 env copies as when this was measured (with 16, cartpole 40k reached 48.6). Each pass
    # is one gradient step on the whole batch (minibatch_size None): PPO's minibatches (10
    # epochs of 512 rows of 2000-step batches on 16 copies) reached 184.0 against 185.3 on
    # dummy-cartpole 40k and -175.5 against -148.2 on dummy-acrobot 100k, sweep seeds 0-2
    # (bench/results/defaults_sweep_*_appo_minibatches.json; Pendulum's differ).
    "appo": {
        "lr": 2e-3,
        "lambda_": 1.0,
        "num_epochs": 1,
        "train_batch_size": 500,
        "minibatch_size": None,
        "num_envs_per_env_runner": 4,
    },
}


@dataclass(frozen=True)
class ResolvedHyperparameters:
    """The hyperparameters one policy trains with (see :class:`Hyperparameters`)."""

    lr: float
    gamma: float
    lambda_: float
    train_batch_size: int
    minibatch_size: int | None
    """None: the whole batch (A2C). APPO's is rounded to whole rollout fragments where the
    config is built (:func:`ctxtree.training.algorithm.appo_minibatches`)."""
    num_epochs: int
    entropy_coeff: float
    vf_loss_coeff: float
    grad_clip: float
    clip_param: float
    vf_clip_param: float
    num_envs_per_env_runner: int
    standardize_advantages: bool
    """Whether the policy loss's advantages are standardised per batch: A2C's choice
    (``training.a2c``); always for PPO (RLlib's GAE), never for APPO (V-trace)."""


def resolve_hyperparameters(training: TrainingConfig, family: str) -> ResolvedHyperparameters:
    """The hyperparameters ``training.algorithm`` gets on ``family``, defaults filled in."""
    algo = training.algorithm
    on_family = family_spec(family).training_defaults
    merged: dict[str, Any] = {}
    for layer in (DEFAULTS["*"], DEFAULTS.get(algo, {}), on_family.get("*", {})):
        merged.update(layer)
    merged.update(on_family.get(algo, {}))
    override: Hyperparameters = getattr(training, algo)  # a2c's has no epochs (schema)
    for section in (training.common, override):
        merged.update({k: v for k, v in section.model_dump().items() if v is not None})
    if training.num_envs_per_env_runner is not None:
        merged["num_envs_per_env_runner"] = training.num_envs_per_env_runner
    if algo == "a2c":
        merged.update(num_epochs=1, minibatch_size=None)
    else:
        merged["standardize_advantages"] = algo == "ppo"
    ints = {"train_batch_size", "num_epochs", "minibatch_size", "num_envs_per_env_runner"}
    values: dict[str, Any] = {
        f.name: (
            int(merged[f.name]) if f.name in ints and merged[f.name] is not None else merged[f.name]
        )
        for f in fields(ResolvedHyperparameters)
    }
    return ResolvedHyperparameters(**values)
