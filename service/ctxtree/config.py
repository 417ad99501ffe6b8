"""Job configuration: one pydantic schema per YAML section, and errors that name the field.

A job file is read with ``yaml.safe_load`` only; nothing in it is imported or evaluated. Every
schema forbids unknown keys and non-finite numbers. Checks that need more than one section
(a feature naming a simulator parameter of the chosen env family, sampled values inside
physical bounds) run in :func:`ctxtree.job.load_job` after the schemas, so that a bad job is
refused before anything trains.
"""

from __future__ import annotations

import hashlib
import json
import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from ctxtree.experiment_config import ExperimentConfig
from ctxtree.training_config import TrainingConfig
from ctxtree.tree_config import ClusteringConfig, TreeConfig


class ConfigError(ValueError):
    """A job config value that cannot be used; names the field path and the offending value."""

    def __init__(self, path: str, value: Any, message: str) -> None:
        self.path = path
        self.value = value
        self.message = message
        super().__init__(f"{path} = {value!r}: {message}")


class _Section(BaseModel):
    """Base of every config section: frozen, unknown keys and NaN/inf refused."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


IdRange = Annotated[tuple[int, int], Field(description="inclusive [first, last] context ids")]


class RangeSpec(_Section):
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
        if self.dist == "normal" and self.std < 0:
            raise ValueError(f"std must be >= 0, got {self.std}")
        if self.dist == "uniform" and not self.high > self.low:
            raise ValueError(f"uniform needs high > low, got low={self.low}, high={self.high}")
        if self.ids[0] > self.ids[1]:
            raise ValueError(f"ids {list(self.ids)}: first must be <= last")
        return self


class FeatureSpec(_Section):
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


class TransformSpec(_Section):
    """A simulator parameter set to ``bias + sum(coef * feature)`` of transformation features."""

    param: str
    """Simulator parameter that the combination sets."""
    terms: dict[str, float] = Field(min_length=1)
    """Transformation feature name -> coefficient (paper V-B: {c_g2: 1, c_g1: -1})."""
    bias: float = 0.0
    """Constant added to the combination."""


class GroupSpec(_Section):
    """A declared true group of contexts (used for evaluation and cluster quality only)."""

    ids: IdRange
    """Inclusive range [first, last] of context ids in this group."""
    label: str = Field(min_length=1)
    """Group label."""


class ContextsConfig(_Section):
    """The context set of the cMDP: N contexts sampled from per-feature distributions."""

    n: int = Field(ge=1)
    """Number of contexts N (ids 0..n-1)."""
    seed: int = 0
    """Seed of the context sampler (same seed, same set)."""
    features: list[FeatureSpec] = Field(min_length=1)
    """Observed features, in context-vector order."""
    transformations: list[TransformSpec] = []
    """Simulator parameters set by linear combinations of transformation features."""
    fixed: dict[str, float] = {}
    """Simulator parameters set to one value for every context (not observed)."""
    groups: list[GroupSpec] = []
    """Optional true groups; when given they must cover ids 0..n-1 exactly once."""


class EnvConfig(_Section):
    """Which contextual environment family the job trains on."""

    family: Literal["pendulum", "cartpole", "acrobot", "asset_allocation", "toy"]
    """Env family: CARL Pendulum/CartPole/Acrobot, OR-Gym asset allocation, or the paper's
    Figure 2 toy env."""
    max_episode_steps: int | None = Field(default=None, ge=1)
    """Episode length cap; None keeps the base env's own (200 Pendulum, 500 CartPole/Acrobot)."""


class JobConfig(_Section):
    """A whole ctxtree job (the YAML file)."""

    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")
    """Job name (letters, digits, ``_.-``); used in run directories and reports."""
    description: str = ""
    """Free text shown by ``ctxtree validate``."""
    env: EnvConfig
    """The env family."""
    contexts: ContextsConfig
    """The context set."""
    training: TrainingConfig = TrainingConfig()
    """Algorithm and hyperparameters of every policy the job trains."""
    clustering: ClusteringConfig = ClusteringConfig()
    """How context embeddings are clustered."""
    tree: TreeConfig = TreeConfig()
    """Algorithm 1's tree: split rule, depth, sizes, budgets."""
    experiment: ExperimentConfig | None = None
    """A comparison of methods; when present, ``ctxtree run`` runs it instead of the tree
    alone."""

    def config_hash(self) -> str:
        """Stable hash of the validated config, stored with runs to refuse a changed job."""
        blob = json.dumps(self.model_dump(mode="json", exclude_none=True), sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _format_loc(loc: tuple[Any, ...]) -> str:
    """Turn a pydantic error location into ``a.b[2].c``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif str(part).startswith(("function-", "tagged-union")):
            continue
        else:
            out += f".{part}" if out else str(part)
    return out or "<root>"


def first_error(err: ValidationError) -> ConfigError:
    """The first pydantic error as a ConfigError naming the field path and its input."""
    e = err.errors(include_url=False)[0]
    msg = e["msg"].removeprefix("Value error, ")
    return ConfigError(_format_loc(e["loc"]), e.get("input"), msg)


def reject_non_finite(node: Any, path: str) -> None:
    """Refuse NaN/inf anywhere (also in free-form maps the schemas cannot see into)."""
    if isinstance(node, float) and not math.isfinite(node):
        raise ConfigError(path or "<root>", node, "must be a finite number")
    if isinstance(node, dict):
        for key, value in node.items():
            reject_non_finite(value, f"{path}.{key}" if path else str(key))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            reject_non_finite(value, f"{path}[{i}]")
