"""The ``experiment`` section: which methods, algorithms and seeds a comparison runs, and how
it is evaluated (the paper's protocol and the paired one)."""

from __future__ import annotations

from typing import Literal, get_args

from pydantic import Field, field_validator

from ctxtree.config.base import StrictSection
from ctxtree.config.training import Algorithm, Architecture

Method = Literal["algo1", "base", "direct", "oracle", "base_fair"]
METHODS: tuple[str, ...] = get_args(Method)
"""Every method, in the order tables list them."""


def _unique(values: list, what: str) -> list:
    if len(set(values)) != len(values):
        raise ValueError(f"{what} must not repeat, got {values}")
    return values


class ExperimentConfig(StrictSection):
    """A comparison of methods (Section V): every method for every algorithm and seed."""

    methods: list[Method] | None = Field(default=None, min_length=1)
    """algo1 (the tree), base (one F0 policy), direct (K-means on raw contexts, one F0 policy
    per cluster), oracle (one F0 policy per declared true group) and base_fair (one F0 policy
    with Algorithm 1's total env steps). None: all of them (oracle only with groups)."""
    algorithms: list[Algorithm] | None = Field(default=None, min_length=1)
    """RLlib algorithms to compare (Table III); None: training.algorithm only."""
    seeds: list[int] | None = Field(default=None, min_length=1)
    """Training seeds, one full comparison each; None: training.seed only."""
    episodes: int = Field(default=200, ge=2)
    """Paired protocol: episodes in the common, stratified evaluation set."""
    n_mc: int = Field(default=100, ge=2)
    """The paper's protocol: episodes per policy, contexts drawn from its own cluster."""
    held_out: bool = True
    """Also evaluate on a fresh context sample from the same distribution (unseen contexts)."""
    held_out_seed: int | None = None
    """Sampler seed of the held-out contexts; None: contexts.seed + 1."""
    eval_seed: int = 12345
    """Seed of the evaluation episode sets (context draws and initial states)."""
    baseline_architecture: Architecture = "f0"
    """Critic of the baseline policies: f0 as the paper's baselines; f1 gives them Algorithm
    1's critic, so that a difference between algo1 and the oracle is the clustering's alone."""
    standardize_direct: bool = False
    """Standardise the raw contexts before direct K-means (the paper does not)."""

    @field_validator("methods", "algorithms", "seeds")
    @classmethod
    def _no_repeats(cls, value: list | None) -> list | None:
        return None if value is None else _unique(value, "entries")
