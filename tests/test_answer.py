"""The answer first: differences from the fair F1 base over seeds, wins and losses apart, and
the aggregate over settings (IQM, stratified bootstrap)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from ctxtree.experiments.answer import answer_line, differences
from ctxtree.statistics import iqm, stratified_bootstrap_iqm


def _cells() -> pd.DataFrame:
    """Three seeds: algo1 beats the fair base on seed 0, loses on seed 1, ties on seed 2."""
    rows = []
    for seed, (a, b, p) in enumerate([(10.0, 4.0, 0.001), (2.0, 6.0, 0.01), (5.0, 5.5, 0.6)]):
        rows += [
            {"algorithm": "ppo", "seed": seed, "method": "algo1", "value": a},
            {"algorithm": "ppo", "seed": seed, "method": "base", "value": b - 20},
            {
                "algorithm": "ppo",
                "seed": seed,
                "method": "base_fair-f1",
                "value": b,
                "diff": a - b,
                "p_paired": p,
            },
        ]
    return pd.DataFrame(rows)


def test_differences_from_the_fair_base_count_wins_and_losses_apart():
    diffs = {d.method: d for d in differences(_cells(), "ppo")}
    assert set(diffs) == {"algo1", "base"}
    algo1 = diffs["algo1"]
    assert algo1.per_seed == pytest.approx((6.0, -4.0, -0.5))
    assert algo1.mean == pytest.approx(0.5)
    assert (algo1.wins, algo1.losses) == (1, 1)
    assert algo1.verdict == "level" and algo1.low < 0 < algo1.high
    assert diffs["base"].verdict == "below" and diffs["base"].wins is None
    line = answer_line(list(diffs.values()))
    assert "0.5 [" in line and "above in 1 and below in 1 of 3 seeds" in line


def test_no_fair_base_no_answer():
    cells = _cells()
    assert differences(cells[cells["method"] != "base_fair-f1"], "ppo") == []


def test_iqm_is_the_25_percent_trimmed_mean_and_its_interval_covers_it():
    rng = np.random.default_rng(3)
    tasks = [rng.normal(mu, 1.0, size=5) for mu in (0.0, 1.0, 2.0)]
    agg = stratified_bootstrap_iqm(tasks, resamples=2000)
    pooled = np.concatenate(tasks)
    assert agg.value == pytest.approx(stats.trim_mean(pooled, 0.25))
    assert agg.value == pytest.approx(iqm(pooled))
    assert agg.low < agg.value < agg.high and (agg.n_tasks, agg.n_runs) == (3, 15)


def test_the_stratified_bootstrap_never_drops_a_task():
    """One task of constant runs far above the rest: every resample keeps all five of its runs,
    so the IQM's interval stays where the strata put it (a pooled bootstrap would wander)."""
    tasks = [[0.0] * 5, [0.0] * 5, [10.0] * 5]
    agg = stratified_bootstrap_iqm(tasks, resamples=500)
    assert agg.low == agg.high == agg.value == pytest.approx(iqm([0.0] * 10 + [10.0] * 5))
    with pytest.raises(ValueError, match="no runs"):
        stratified_bootstrap_iqm([[]])
