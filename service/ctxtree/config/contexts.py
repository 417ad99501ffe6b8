"""The ``contexts`` section: N contexts drawn from per-feature distributions per id range."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BeforeValidator, Field, model_validator

from ctxtree.config.base import MAX_CONTEXTS, Seed, StrictSection


def _pair(value: object) -> object:
    """YAML and JSON give ``[first, last]`` as a list; the schema keeps a tuple."""
    return tuple(value) if isinstance(value, list) else value


IdRange = Annotated[
    tuple[int, int],
    BeforeValidator(_pair),
    Field(description="inclusive [first, last] context ids"),
]


class RangeSpec(StrictSection):
    """How one feature is drawn for the contexts whose ids lie in ``ids``."""

    ids: IdRange
    """Inclusive range [first, last] of context ids this distribution applies to."""
    dist: Literal["normal", "uniform", "constant"]
    """Distribution family: normal(mean, std), uniform(low, high) or constant(value)."""
    mean: float | None = None
    """Mean of a normal distribution."""
    std: float | None = None
    """Standard deviation of a normal distribution (>= 0)."""
    low: float | None = None
    """Lower bound of a uniform distribution."""
    high: float | None = None
    """Upper bound of a uniform distribution (> low)."""
    value: float | None = None
    """The value of a constant distribution."""

    @model_validator(mode="after")
    def _check_params(self) -> RangeSpec:
        needed = {"normal": ("mean", "std"), "uniform": ("low", "high"), "constant": ("value",)}
        for name in needed[self.dist]:
            if getattr(self, name) is None:
                raise ValueError(f"dist {self.dist!r} needs field {name!r}")
        extra = {"mean", "std", "low", "high", "value"} - set(needed[self.dist])
        for name in sorted(extra):
            if getattr(self, name) is not None:
                raise ValueError(f"field {name!r} is not used by dist {self.dist!r}")
        if self.dist == "normal" and self.std is not None and self.std < 0:
            raise ValueError(f"std must be >= 0, got {self.std}")
        high, low = self.high, self.low
        if self.dist == "uniform" and high is not None and low is not None and not high > low:
            raise ValueError(f"uniform needs high > low, got low={self.low}, high={self.high}")
        if self.ids[0] > self.ids[1]:
            raise ValueError(f"ids {list(self.ids)}: first must be <= last")
        return self


class FeatureSpec(StrictSection):
    """One observed context feature: what the agent sees, and whether it reaches the simulator."""

    name: str = Field(min_length=1)
    """Feature name; the order of features is the order of the context vector."""
    kind: Literal["effective", "dummy", "transformation"]
    """effective: sets simulator parameter ``param``; dummy: observed only; transformation:
    observed, and enters the linear combinations of ``contexts.transformations``."""
    param: str | None = None
    """Simulator parameter an effective feature sets (defaults to ``name``)."""
    ranges: list[RangeSpec] = Field(min_length=1)
    """Distributions per id range; together they must cover ids 0..n-1 exactly once."""

    @model_validator(mode="after")
    def _check_param(self) -> FeatureSpec:
        if self.kind != "effective" and self.param is not None:
            raise ValueError(f"param is only for effective features, not {self.kind!r}")
        return self

    @property
    def target(self) -> str | None:
        """The simulator parameter this feature sets directly, if any."""
        if self.kind != "effective":
            return None
        return self.param or self.name


class TransformSpec(StrictSection):
    """A simulator parameter set to ``bias + sum(coef * feature)`` of transformation features."""

    param: str
    """Simulator parameter that the combination sets."""
    terms: dict[str, float] = Field(min_length=1)
    """Transformation feature name -> coefficient (paper V-B: {c_g2: 1, c_g1: -1})."""
    bias: float = 0.0
    """Constant added to the combination."""


class GroupSpec(StrictSection):
    """A declared true group of contexts (used for evaluation and cluster quality only)."""

    ids: IdRange
    """Inclusive range [first, last] of context ids in this group."""
    label: str = Field(min_length=1)
    """Group label."""


class ContextsConfig(StrictSection):
    """The context set of the cMDP: N contexts sampled from per-feature distributions."""

    n: int = Field(ge=1, le=MAX_CONTEXTS)
    """Number of contexts N (ids 0..n-1), at most 1,000,000."""
    seed: Seed = 0
    """Seed of the context sampler (same seed, same set)."""
    features: list[FeatureSpec] = Field(min_length=1)
    """Observed features, in context-vector order."""
    transformations: list[TransformSpec] = Field(default_factory=list)
    """Simulator parameters set by linear combinations of transformation features."""
    fixed: dict[str, float] = Field(default_factory=dict)
    """Simulator parameters set to one value for every context (not observed)."""
    groups: list[GroupSpec] = Field(default_factory=list)
    """Optional true groups; when given they must cover ids 0..n-1 exactly once."""
    accept_no_effect: list[str] = Field(default_factory=list)
    """Simulator parameters driven by a feature that the effect check found to change
    nothing, run deliberately anyway (a paper's setting kept as written; see
    ctxtree.envs.effects)."""
