"""Evaluation statistics against hand computations and scipy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from ctxtree.envs import env_config, make_env
from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import load_job
from ctxtree.statistics import (
    Estimate,
    composite_value,
    mean_se,
    paired_comparison,
    welch_from_estimates,
)
from ctxtree.training.rollout import paired_episode_set, run_episodes

from conftest import JOBS


def test_composite_value_and_se_by_hand():
    est = composite_value([Estimate(-200.0, 10.0), Estimate(-1700.0, 30.0)], sizes=[150, 50])
    assert est.value == pytest.approx(0.75 * -200 + 0.25 * -1700)
    assert est.se == pytest.approx(np.sqrt(0.75**2 * 100 + 0.25**2 * 900))


def test_welch_matches_scipy_on_samples():
    rng = np.random.default_rng(0)
    a, b = rng.normal(0, 1, 40), rng.normal(0.5, 2, 60)
    p = welch_from_estimates(mean_se(a), len(a), mean_se(b), len(b))
    assert p == pytest.approx(stats.ttest_ind(a, b, equal_var=False).pvalue, rel=1e-9)


def test_paired_test_matches_scipy_and_bootstrap_covers_the_mean():
    rng = np.random.default_rng(1)
    a = rng.normal(0, 5, 100)
    b = a - 1.0 + rng.normal(0, 0.5, 100)
    cmp = paired_comparison(a, b, seed=3)
    assert cmp.p_value == pytest.approx(stats.ttest_rel(a, b).pvalue, rel=1e-9)
    assert cmp.mean_difference == pytest.approx(np.mean(a - b))
    assert cmp.ci_low < cmp.mean_difference < cmp.ci_high and cmp.ci_low > 0.8
    with pytest.raises(ValueError, match="length"):
        paired_comparison(a, b[:-1])


def test_paired_episode_set_is_stratified_seeded_and_shared():
    cs = sample_contexts(load_job(JOBS / "dummy-pendulum.yaml").contexts)
    one = paired_episode_set(cs.ids, cs.groups, episodes=101, seed=7)
    two = paired_episode_set(cs.ids, cs.groups, episodes=101, seed=7)
    assert one == two and len(one) == 101
    low = sum(e.context_id < 100 for e in one)
    assert low in (50, 51)
    assert paired_episode_set(cs.ids, cs.groups, episodes=101, seed=8) != one


def test_every_method_sees_the_same_episodes():
    cs = sample_contexts(load_job(JOBS / "dummy-cartpole.yaml").contexts)
    env = make_env(env_config(family="cartpole", contexts=cs, max_episode_steps=200))
    episodes = paired_episode_set(cs.ids, cs.groups, episodes=10, seed=0)
    seen: list[tuple] = []

    def recording(obs, ctx):
        seen.append((obs.tobytes(), ctx.tobytes()))
        return np.zeros(1, dtype=np.int64)

    first = run_episodes(recording, env, episodes)
    trace, seen[:] = list(seen), []
    second = run_episodes(recording, env, episodes)
    np.testing.assert_array_equal(first, second)
    assert seen == trace
