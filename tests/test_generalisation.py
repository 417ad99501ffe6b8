"""Interpolation and extrapolation sets: inside and outside each group's training range."""

from __future__ import annotations

import numpy as np

from ctxtree.envs.contexts import sample_contexts
from ctxtree.experiments.generalisation import shifted_contexts
from ctxtree.families import family_spec
from ctxtree.job import load_job

from conftest import JOBS


def _ranges(contexts, group):
    rows = contexts.groups == group
    return contexts.observed[rows].min(axis=0), contexts.observed[rows].max(axis=0)


def test_interpolation_is_inside_and_extrapolation_outside_each_groups_range():
    job = load_job(JOBS / "dummy-pendulum.yaml")
    train = sample_contexts(job.contexts)
    inside = shifted_contexts(job, train, shift="interpolation", seed=1)
    outside = shifted_contexts(job, train, shift="extrapolation", seed=1)
    for shifted in (inside, outside):
        assert np.array_equal(shifted.ids, train.ids)
        assert np.array_equal(shifted.groups, train.groups)
        seen = {v.tobytes() for v in train.observed}
        assert not any(v.tobytes() in seen for v in shifted.observed)  # all unseen
    for group in np.unique(train.groups):
        low, high = _ranges(train, group)
        rows = train.groups == group
        vals = inside.observed[rows]
        assert (vals >= low - 1e-4).all() and (vals <= high + 1e-4).all()
        out = outside.observed[rows]
        beyond = (out < low - 1e-6) | (out > high + 1e-6)
        width = high - low
        assert beyond.mean() > 0.9  # a few pulled back inside to stay physical, at most
        assert (out >= low - 0.25 * width - 1e-3).all() and (
            out <= high + 0.25 * width + 1e-3
        ).all()
    # simulator parameters follow the features and stay physical (g here is effective)
    g = family_spec("pendulum").parameters["g"]
    assert np.allclose(outside.params["g"], outside.observed[:, 0], rtol=1e-5)
    assert not any(g.violates(float(v)) for v in outside.params["g"])


def test_transformation_parameters_follow_the_shifted_features():
    job = load_job(JOBS / "transformation-pendulum.yaml")
    train = sample_contexts(job.contexts)
    outside = shifted_contexts(job, train, shift="extrapolation", seed=3)
    t = job.contexts.transformations[0]
    col = {n: outside.observed[:, i].astype(np.float64) for i, n in enumerate(train.feature_names)}
    expected = t.bias + sum(c * col[n] for n, c in t.terms.items())
    assert np.allclose(outside.params[t.param], expected, rtol=1e-4, atol=1e-3)
