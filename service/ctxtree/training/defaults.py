"""ctxtree's hyperparameter defaults per env family and algorithm, and how a job overrides them.

Most general first: every algorithm on every family, then the algorithm, then the family,
then the family and algorithm; the job's ``training.common`` and ``training.<algorithm>``
win over all of them.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from ctxtree.config import ConfigError
from ctxtree.config.training import Hyperparameters, TrainingConfig

NO_VF_CLIP = 1e6

DEFAULTS: dict[tuple[str, str], dict[str, float]] = {
    ("*", "*"): {
        "lr": 3e-4,
        "gamma": 0.99,
        "lambda_": 0.95,
        "train_batch_size": 2000,
        "minibatch_size": 128,
        "num_epochs": 10,
        "entropy_coeff": 0.0,
        "vf_loss_coeff": 0.5,
        "grad_clip": 0.5,
        "clip_param": 0.2,
        "vf_clip_param": NO_VF_CLIP,
    },
    # A2C: small synchronous batches, many single steps. Measured on dummy-cartpole at 30k
    # steps, seeds 0-2, smoothed return (F1 / F0): lr 1e-3 gave 67, 105, 49 / 165, 169, 102;
    # 2e-3 gave 38, 68, 56 / 68, 186, 143 (it overshoots late in training); 7e-4 with
    # 500-step batches stayed near 35.
    ("*", "a2c"): {"lr": 1e-3, "train_batch_size": 128, "grad_clip": 10.0},
    # APPO: V-trace (lambda 1), one pass per batch; lr 2e-3 reached 60-120 at 40k steps.
    ("*", "appo"): {"lr": 2e-3, "lambda_": 1.0, "num_epochs": 1, "train_batch_size": 500},
    ("pendulum", "*"): {"gamma": 0.95, "lambda_": 0.1, "minibatch_size": 64, "num_epochs": 6},
    ("toy", "*"): {"gamma": 0.9, "train_batch_size": 1000},
    ("asset_allocation", "*"): {"gamma": 1.0, "lambda_": 1.0},
}
OBS_SCALE: dict[str, list[float]] = {
    # Per-dimension divisors of the raw state (cash ~1000, prices ~10, holdings ~100).
    "asset_allocation": [1000.0, 10.0, 10.0, 10.0, 100.0, 100.0, 100.0],
}
A2C_FIXED = ("num_epochs", "minibatch_size")
"""A2C takes one gradient step on the whole batch: these are not A2C's to set."""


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


def resolve_hyperparameters(training: TrainingConfig, family: str) -> ResolvedHyperparameters:
    """The hyperparameters ``training.algorithm`` gets on ``family``, defaults filled in.

    Raises:
        ConfigError: ``training.a2c`` sets what A2C does not have (epochs, minibatches).
    """
    algo = training.algorithm
    merged: dict[str, Any] = {}
    for key in (("*", "*"), ("*", algo), (family, "*"), (family, algo)):
        merged.update(DEFAULTS.get(key, {}))
    override: Hyperparameters = getattr(training, algo)
    if algo == "a2c":
        for name in A2C_FIXED:
            if getattr(override, name) is not None:
                raise ConfigError(
                    f"training.a2c.{name}",
                    getattr(override, name),
                    "A2C takes one gradient step on the whole batch (no epochs or minibatches)",
                )
    for section in (training.common, override):
        merged.update({k: v for k, v in section.model_dump().items() if v is not None})
    if algo == "a2c":
        merged.update(num_epochs=1, minibatch_size=None)
    ints = {"train_batch_size", "num_epochs", "minibatch_size"}
    values = {
        f.name: (
            int(merged[f.name]) if f.name in ints and merged[f.name] is not None else merged[f.name]
        )
        for f in fields(ResolvedHyperparameters)
    }
    return ResolvedHyperparameters(**values)
