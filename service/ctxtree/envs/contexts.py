"""The cMDP context set: sampling from the job config, checks, and its Parquet table.

A :class:`ContextSet` holds, per context id, the observed feature vector the agent sees and
the simulator parameters that context actually sets (effective features, transformations,
fixed values). Dummy features are observed and never reach the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
import pyarrow as pa

from ctxtree.config import ConfigError, ContextsConfig, JobConfig, RangeSpec
from ctxtree.families import family_spec
from ctxtree.parquet_reads import read_parquet

SCHEMA_VERSION = "1"
FEATURE_PREFIX = "feature_"
PARAM_PREFIX = "param_"


@dataclass(frozen=True)
class ContextSet:
    """N contexts: ids, observed vectors (N x d, float32), simulator params, true groups."""

    ids: np.ndarray
    feature_names: tuple[str, ...]
    observed: np.ndarray
    params: dict[str, np.ndarray]
    groups: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.ids)

    def params_of(self, index: int) -> dict[str, float]:
        """Simulator parameters of the context at row ``index``."""
        return {name: float(values[index]) for name, values in self.params.items()}

    def subset(self, context_ids: np.ndarray | list[int]) -> ContextSet:
        """The contexts with the given ids, in the given order."""
        pos = {int(c): i for i, c in enumerate(self.ids)}
        try:
            rows = np.array([pos[int(c)] for c in context_ids], dtype=np.int64)
        except KeyError as err:
            raise KeyError(f"context id {err.args[0]} is not in this context set") from None
        return ContextSet(
            ids=self.ids[rows],
            feature_names=self.feature_names,
            observed=self.observed[rows],
            params={k: v[rows] for k, v in self.params.items()},
            groups=None if self.groups is None else self.groups[rows],
        )

    def to_arrow(self, *, metadata: dict[str, str] | None = None) -> pa.Table:
        """One row per context: context_id, feature_<name>..., param_<name>..., group."""
        cols: dict[str, Any] = {"context_id": pa.array(self.ids, pa.int64())}
        for j, name in enumerate(self.feature_names):
            cols[FEATURE_PREFIX + name] = pa.array(self.observed[:, j], pa.float32())
        for name, values in self.params.items():
            cols[PARAM_PREFIX + name] = pa.array(values, pa.float64())
        groups = None if self.groups is None else self.groups.astype(str)
        cols["group"] = pa.array(groups if groups is not None else [None] * len(self), pa.string())
        meta = {"ctxtree.schema_version": SCHEMA_VERSION, "ctxtree.table": "contexts"}
        meta.update(metadata or {})
        return pa.table(cols).replace_schema_metadata(meta)

    @classmethod
    def from_arrow(cls, table: pa.Table) -> ContextSet:
        """Inverse of :meth:`to_arrow`."""
        names = table.column_names
        features = tuple(n[len(FEATURE_PREFIX) :] for n in names if n.startswith(FEATURE_PREFIX))
        observed = np.stack(
            [table[FEATURE_PREFIX + f].to_numpy().astype(np.float32) for f in features], axis=1
        )
        params = {
            n[len(PARAM_PREFIX) :]: table[n].to_numpy().astype(np.float64)
            for n in names
            if n.startswith(PARAM_PREFIX)
        }
        group_col = table["group"].to_pylist()
        groups = None if all(g is None for g in group_col) else np.array(group_col, dtype=object)
        return cls(
            ids=table["context_id"].to_numpy().astype(np.int64),
            feature_names=features,
            observed=observed,
            params=params,
            groups=groups,
        )

    def to_payload(self) -> dict[str, Any]:
        """Plain-Python form, small and picklable, for RLlib env configs."""
        return {
            "ids": self.ids.tolist(),
            "feature_names": list(self.feature_names),
            "observed": self.observed.tolist(),
            "params": {k: v.tolist() for k, v in self.params.items()},
            "groups": None if self.groups is None else [str(g) for g in self.groups],
        }

    @classmethod
    def from_payload(cls, payload: dict[str, Any]) -> ContextSet:
        """Inverse of :meth:`to_payload`."""
        groups = payload.get("groups")
        return cls(
            ids=np.asarray(payload["ids"], dtype=np.int64),
            feature_names=tuple(payload["feature_names"]),
            observed=np.asarray(payload["observed"], dtype=np.float32).reshape(
                len(payload["ids"]), len(payload["feature_names"])
            ),
            params={k: np.asarray(v, dtype=np.float64) for k, v in payload["params"].items()},
            groups=None if groups is None else np.asarray(groups, dtype=object),
        )


def read_contexts(path: str | Path) -> ContextSet:
    """Read a context table (``ctxtree contexts --out``, a run's ``contexts.parquet``)."""
    return ContextSet.from_arrow(read_parquet(path))


def _draw(spec: RangeSpec, rng: np.random.Generator, size: int) -> np.ndarray:
    """Draw ``size`` values from one range's distribution."""
    # RangeSpec's validator guarantees the fields its distribution needs are set.
    if spec.dist == "normal":
        return rng.normal(cast(float, spec.mean), cast(float, spec.std), size)
    if spec.dist == "uniform":
        return rng.uniform(cast(float, spec.low), cast(float, spec.high), size)
    return np.full(size, spec.value, dtype=np.float64)


def sample_features(cfg: ContextsConfig) -> np.ndarray:
    """Observed feature matrix (n x d, float64), one seeded stream per feature.

    Each feature draws from its own generator ``default_rng([seed, feature_index])``, so adding a
    feature to a job does not change the values of the others.
    """
    out = np.empty((cfg.n, len(cfg.features)), dtype=np.float64)
    for j, feature in enumerate(cfg.features):
        rng = np.random.default_rng([cfg.seed, j])
        for spec in feature.ranges:
            first, last = spec.ids
            out[first : last + 1, j] = _draw(spec, rng, last - first + 1)
    return out


def simulator_params(cfg: ContextsConfig, values: np.ndarray) -> dict[str, np.ndarray]:
    """Simulator parameter values per context from effective features, transformations, fixed."""
    column = {f.name: values[:, j] for j, f in enumerate(cfg.features)}
    params: dict[str, np.ndarray] = {}
    for feature in cfg.features:
        if feature.target is not None:
            params[feature.target] = column[feature.name].copy()
    for t in cfg.transformations:
        combo = np.full(len(values), t.bias, dtype=np.float64)
        for name, coef in t.terms.items():
            combo += coef * column[name]
        params[t.param] = combo
    for name, value in cfg.fixed.items():
        params[name] = np.full(len(values), value, dtype=np.float64)
    return params


def _groups(cfg: ContextsConfig) -> np.ndarray | None:
    """Declared true group label per context, or None."""
    if not cfg.groups:
        return None
    out = np.empty(cfg.n, dtype=object)
    for g in cfg.groups:
        out[g.ids[0] : g.ids[1] + 1] = g.label
    return out


def sample_contexts(cfg: ContextsConfig) -> ContextSet:
    """Sample the context set a (validated) contexts section describes."""
    values = sample_features(cfg)
    return ContextSet(
        ids=np.arange(cfg.n, dtype=np.int64),
        feature_names=tuple(f.name for f in cfg.features),
        observed=values.astype(np.float32),
        params=simulator_params(cfg, values),
        groups=_groups(cfg),
    )


# ----------------------------------------------------------------------------- checks


def _check_cover(ranges: list[tuple[int, int]], n: int, path: str) -> None:
    """Id ranges must cover 0..n-1 exactly once: no overlap, no gap, nothing past n-1."""
    order = sorted(range(len(ranges)), key=lambda i: ranges[i][0])
    expected = 0
    for i in order:
        first, last = ranges[i]
        where = f"{path}[{i}].ids"
        if first < expected:
            raise ConfigError(where, [first, last], f"overlaps an earlier range (ids < {expected})")
        if first > expected:
            raise ConfigError(where, [first, last], f"leaves ids {expected}..{first - 1} uncovered")
        if last >= n:
            raise ConfigError(where, [first, last], f"goes past the last id {n - 1} (n = {n})")
        expected = last + 1
    if expected != n:
        raise ConfigError(f"{path}", None, f"ids {expected}..{n - 1} are not covered (n = {n})")


def _claim(job: JobConfig, seen: dict[str, str], param: str, path: str) -> None:
    """Record that ``path`` sets simulator parameter ``param``; refuse unknown or repeated ones."""
    family = job.env.family
    spec = family_spec(family)
    allowed = spec.parameters
    if param in spec.misnamed:
        raise ConfigError(path, param, spec.misnamed[param])
    if param not in allowed:
        known = ", ".join(sorted(allowed))
        raise ConfigError(path, param, f"unknown {family} parameter; known: {known}")
    if param in seen:
        raise ConfigError(path, param, f"parameter already set by {seen[param]}")
    seen[param] = path


def _check_names(job: JobConfig) -> None:
    """Feature names unique; effective/transformation targets are real, settable, set once."""
    cfg = job.contexts
    seen: dict[str, str] = {}
    kinds = {f.name: f.kind for f in cfg.features}
    names = [f.name for f in cfg.features]
    for i, f in enumerate(cfg.features):
        if names.index(f.name) != i:
            raise ConfigError(f"contexts.features[{i}].name", f.name, "duplicate feature name")
        if f.target is not None:
            _claim(job, seen, f.target, f"contexts.features[{i}].param")
    for i, t in enumerate(cfg.transformations):
        _claim(job, seen, t.param, f"contexts.transformations[{i}].param")
        for name in t.terms:
            if kinds.get(name) != "transformation":
                raise ConfigError(
                    f"contexts.transformations[{i}].terms",
                    name,
                    "must name a feature of kind 'transformation'",
                )
    for name in cfg.fixed:
        _claim(job, seen, name, f"contexts.fixed.{name}")


def _check_draws(cfg: ContextsConfig) -> np.ndarray:
    """Sample the features; every value must be finite as stored (float32), and a uniform's
    width finite for numpy to draw it."""
    for i, f in enumerate(cfg.features):
        for j, r in enumerate(f.ranges):
            if r.dist == "uniform" and not np.isfinite(cast(float, r.high) - cast(float, r.low)):
                where = f"contexts.features[{i}].ranges[{j}]"
                raise ConfigError(where, [r.low, r.high], "uniform range too wide to draw from")
    with np.errstate(over="ignore"):
        values = sample_features(cfg)
        stored = values.astype(np.float32)
    for j, f in enumerate(cfg.features):
        bad = np.flatnonzero(~np.isfinite(stored[:, j]))
        if bad.size:
            k = int(bad[0])
            raise ConfigError(
                f"contexts.features[{j}]",
                float(values[k, j]),
                f"{f.name} of context {k} is not finite as float32 (|x| > 3.4e38; "
                f"{bad.size} of {cfg.n} contexts)",
            )
    return values


def _check_values(job: JobConfig) -> None:
    """Every simulator value each context would set lies inside its physical bounds."""
    cfg = job.contexts
    allowed = family_spec(job.env.family).parameters
    values = _check_draws(cfg)
    params = simulator_params(cfg, values)
    origin = {f.target: f"contexts.features[{i}]" for i, f in enumerate(cfg.features) if f.target}
    origin.update(
        {t.param: f"contexts.transformations[{i}]" for i, t in enumerate(cfg.transformations)}
    )
    origin.update({name: f"contexts.fixed.{name}" for name in cfg.fixed})
    for name, column in params.items():
        spec = allowed[name]
        bad = np.flatnonzero([spec.violates(v) for v in column])
        if bad.size:
            k = int(bad[0])
            bound = f"[{spec.low}, {spec.high}{')' if spec.high_open else ']'}"
            raise ConfigError(
                origin[name],
                float(column[k]),
                f"{name} of context {k} is outside its physical range {bound}"
                f" ({bad.size} of {cfg.n} contexts)",
            )


def check_contexts(job: JobConfig) -> None:
    """Cross-field checks of the contexts section against the env family.

    Raises:
        ConfigError: naming the field path and the value at fault.
    """
    cfg = job.contexts
    for i, f in enumerate(cfg.features):
        _check_cover([r.ids for r in f.ranges], cfg.n, f"contexts.features[{i}].ranges")
    if cfg.groups:
        _check_cover([g.ids for g in cfg.groups], cfg.n, "contexts.groups")
    _check_names(job)
    _check_values(job)
