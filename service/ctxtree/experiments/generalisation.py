"""Interpolation and extrapolation context sets, CARL's way (Kirk et al.'s protocol): a
policy trained on part of each feature's range is tested inside it and outside it.

Per true group (all contexts when no groups are declared), each observed feature's training
range is [min, max] over the group's training contexts. The *interpolation* set draws every
feature uniformly inside its group's range, in combinations training never saw; the
*extrapolation* set draws every feature outside it, by up to ``margin`` of the range's width
on a random side (a feature with one value moves by ``margin`` of its magnitude). Simulator
parameters follow from the features as in training (effective features, transformations,
fixed values); a context whose parameters leave their physical bounds is drawn again, up to
a few times, and then pulled back inside its group's range. Both sets keep the training
set's ids and group labels, so the paired protocol stratifies them as it does the others;
their contexts reach Algorithm 1's leaves by the tree's descent (none is a training context).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from ctxtree.config import JobConfig
from ctxtree.envs.contexts import ContextSet, simulator_params
from ctxtree.families import family_spec

Shift = Literal["interpolation", "extrapolation"]
SHIFTS: tuple[Shift, ...] = ("interpolation", "extrapolation")
TRIES = 20


def shifted_contexts(
    job: JobConfig, train: ContextSet, *, shift: Shift, seed: int, margin: float = 0.25
) -> ContextSet:
    """The ``shift`` set of ``train`` (same ids and groups); see the module doc."""
    rng = np.random.default_rng([seed, SHIFTS.index(shift)])
    values = train.observed.astype(np.float64)
    groups = train.groups if train.groups is not None else np.full(len(train), "all", object)
    out = np.empty_like(values)
    for group in dict.fromkeys(groups.tolist()):
        rows = np.flatnonzero(groups == group)
        low, high = values[rows].min(axis=0), values[rows].max(axis=0)
        out[rows] = _draw_valid(job, rng, low, high, len(rows), shift=shift, margin=margin)
    return ContextSet(
        ids=train.ids.copy(),
        feature_names=train.feature_names,
        observed=out.astype(np.float32),
        params=simulator_params(job.contexts, out),
        groups=train.groups,
    )


def _draw_valid(
    job: JobConfig,
    rng: np.random.Generator,
    low: np.ndarray,
    high: np.ndarray,
    n: int,
    *,
    shift: Shift,
    margin: float,
) -> np.ndarray:
    """``n`` feature vectors of one group whose simulator parameters are physical."""
    out = _draw(rng, low, high, n, shift=shift, margin=margin)
    for _ in range(TRIES):
        bad = _unphysical(job, out)
        if not bad.any():
            return out
        out[bad] = _draw(rng, low, high, int(bad.sum()), shift=shift, margin=margin)
    bad = _unphysical(job, out)
    out[bad] = _draw(rng, low, high, int(bad.sum()), shift="interpolation", margin=margin)
    return out


def _draw(
    rng: np.random.Generator,
    low: np.ndarray,
    high: np.ndarray,
    n: int,
    *,
    shift: Shift,
    margin: float,
) -> np.ndarray:
    width = np.where(high > low, high - low, np.abs(high) * 1.0 + 1e-6)
    if shift == "interpolation":
        return rng.uniform(low, np.maximum(high, low + 1e-12), size=(n, len(low)))
    step = rng.uniform(0.0, margin, size=(n, len(low))) * width
    below = rng.uniform(size=(n, len(low))) < 0.5
    return np.where(below, low - step, high + step)


def _unphysical(job: JobConfig, values: np.ndarray) -> np.ndarray:
    """Rows whose simulator parameters leave the family's physical bounds."""
    allowed = family_spec(job.env.family).parameters
    bad = np.zeros(len(values), dtype=bool)
    for name, column in simulator_params(job.contexts, values).items():
        spec = allowed[name]
        bad |= np.array([spec.violates(float(v)) for v in column], dtype=bool)
    return bad
