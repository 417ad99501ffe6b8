"""The ``experiment`` section: which methods, algorithms and seeds a comparison runs, and how
it is evaluated (the paper's protocol and the paired one)."""

from __future__ import annotations

from typing import Literal, get_args

from pydantic import Field, field_validator

from ctxtree.config.base import MAX_BATCH, Seed, StrictSection
from ctxtree.config.training import Algorithm, Architecture

Method = Literal["algo1", "base", "direct", "oracle", "base_fair"]
METHODS: tuple[str, ...] = get_args(Method)
"""Every method, in the order tables list them."""
BASELINE_CRITICS: tuple[Architecture, ...] = ("f0", "f1")
"""The baselines' critics by default: the paper's F0 and Algorithm 1's F1."""


def _unique(values: list, what: str) -> list:
    if len(set(values)) != len(values):
        raise ValueError(f"{what} must not repeat, got {values}")
    return values


class ExperimentConfig(StrictSection):
    """A comparison of methods (Section V): every method for every algorithm and seed."""

    methods: list[Method] | None = Field(default=None, min_length=1)
    """algo1 (the tree), base (one policy), direct (K-means on raw contexts, one policy per
    cluster), oracle (one policy per declared true group) and base_fair (one policy with
    Algorithm 1's total env steps); each baseline once per ``baseline_architecture``.
    None: all of them (oracle only with groups)."""
    algorithms: list[Algorithm] | None = Field(default=None, min_length=1)
    """RLlib algorithms to compare (Table III); None: training.algorithm only."""
    seeds: list[Seed] | None = Field(default=None, min_length=1, max_length=100)
    """Training seeds, one full comparison each; None: training.seed only."""
    episodes: int = Field(default=200, ge=2, le=MAX_BATCH)
    """Paired protocol: episodes in the common, stratified evaluation set."""
    n_mc: int = Field(default=100, ge=2, le=MAX_BATCH)
    """The paper's protocol: episodes per policy, contexts drawn from its own cluster."""
    held_out: bool = True
    """Also evaluate on a fresh context sample from the same distribution (unseen contexts)."""
    held_out_seed: Seed | None = None
    """Sampler seed of the held-out contexts; None: contexts.seed + 1."""
    generalisation: bool = False
    """Also evaluate on interpolation and extrapolation sets (CARL's protocol: inside and
    outside each group's training range of every feature; ctxtree.experiments.generalisation)."""
    extrapolation_margin: float = Field(default=0.25, gt=0, le=10)
    """How far outside its group's training range an extrapolation feature goes, at most,
    as a share of the range's width."""
    eval_seed: Seed = 12345
    """Seed of the evaluation episode sets (context draws and initial states)."""
    baseline_architecture: list[Architecture] = Field(
        default_factory=lambda: list(BASELINE_CRITICS), min_length=1
    )
    """Critics the baselines are trained with, each baseline once per critic: f0 as the
    paper's baselines (``base``), f1 as Algorithm 1's (``base-f1``), so that algo1 vs
    oracle-f1 is the clustering's gain alone and base-f1 vs base the critic's. A single
    value (``f0``) means a list of one."""
    standardize_direct: bool = False
    """Standardise the raw contexts before direct K-means (the paper does not)."""

    @field_validator("baseline_architecture", mode="before")
    @classmethod
    def _one_or_list(cls, value: object) -> object:
        return [value] if isinstance(value, str) else value

    @field_validator("methods", "algorithms", "seeds", "baseline_architecture")
    @classmethod
    def _no_repeats(cls, value: list | None) -> list | None:
        return None if value is None else _unique(value, "entries")
