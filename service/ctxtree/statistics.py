"""Evaluation statistics: the paper's composite value, Welch's test, a paired comparison, and
how well a clustering recovers the true groups.

The paper (Section V) evaluates each cluster's policy on contexts drawn from its own cluster
and reports the composite as the size-weighted mean of the cluster values, with a standard
error from the weighted sum assuming independence; methods are compared with Welch's t-test.
The paired protocol evaluates every method on one common, stratified set of episodes
(context id and initial-state seed), so per-episode differences can be tested directly.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats
from sklearn.metrics import adjusted_rand_score, normalized_mutual_info_score


@dataclass(frozen=True)
class Estimate:
    """A mean with its standard error."""

    value: float
    se: float


def signed(x: float | None) -> str:
    """``x`` to 3 significant digits with its sign, an exact zero as "0" (an interval's bound
    at 0 is not above 0, and "+0" reads as if it were), a missing value as "-"."""
    if x is None:
        return "-"
    return "0" if x == 0 else f"{x:+.3g}"


def signed_interval(mean: float | None, low: float | None, high: float | None) -> str:
    """An estimate with its interval, each :func:`signed`: ``+1.2 [+0.3, +2.1]``."""
    return f"{signed(mean)} [{signed(low)}, {signed(high)}]"


def mean_se(returns: ArrayLike) -> Estimate:
    """Mean and standard error (ddof=1) of episode returns."""
    x = np.asarray(returns, dtype=np.float64)
    return Estimate(float(x.mean()), float(x.std(ddof=1) / np.sqrt(len(x))))


def composite_value(estimates: Sequence[Estimate], sizes: Sequence[int]) -> Estimate:
    """The paper's composite: weights |G_k| / sum |G|, SE = sqrt(sum w_k^2 se_k^2)."""
    w = np.asarray(sizes, dtype=np.float64)
    w = w / w.sum()
    values = np.array([e.value for e in estimates])
    ses = np.array([e.se for e in estimates])
    return Estimate(float(w @ values), float(np.sqrt(np.sum(w**2 * ses**2))))


def welch_from_estimates(a: Estimate, n_a: int, b: Estimate, n_b: int) -> float:
    """Two-sided p-value of Welch's t-test from means, standard errors and sample sizes.

    Works for composite values too (their SE already combines the clusters); the degrees of
    freedom follow Welch-Satterthwaite with the given n.
    """
    va, vb = a.se**2, b.se**2
    if va + vb == 0:  # two constant samples (e.g. every episode timed out): no spread to test
        return float(a.value == b.value)
    t = (a.value - b.value) / np.sqrt(va + vb)
    dof = (va + vb) ** 2 / (va**2 / (n_a - 1) + vb**2 / (n_b - 1))
    return float(2 * stats.t.sf(abs(t), dof))


@dataclass(frozen=True)
class PairedComparison:
    """Per-episode differences of method A minus method B on a common episode set."""

    mean_difference: float
    p_value: float
    ci_low: float
    ci_high: float


def interval_over_seeds(values: Sequence[float]) -> tuple[float, float, float]:
    """Mean and 95% t interval over seeds (n - 1 dof; NaN bounds with one seed)."""
    x = np.asarray(values, dtype=np.float64)
    if len(x) < 2:
        return float(x.mean()), float("nan"), float("nan")
    half = stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / np.sqrt(len(x))
    return float(x.mean()), float(x.mean() - half), float(x.mean() + half)


def paired_comparison(
    a: ArrayLike, b: ArrayLike, *, seed: int = 0, resamples: int = 10_000
) -> PairedComparison:
    """Paired t-test and a percentile bootstrap 95% interval of the mean difference."""
    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if x.shape != y.shape:
        raise ValueError(f"paired samples differ in length: {len(x)} vs {len(y)}")
    d = x - y
    p = float(stats.ttest_rel(x, y).pvalue) if np.any(d != d[0]) else float(d[0] == 0)
    rng = np.random.default_rng(seed)
    boot = d[rng.integers(0, len(d), size=(resamples, len(d)))].mean(axis=1)
    low, high = np.percentile(boot, [2.5, 97.5])
    return PairedComparison(float(d.mean()), p, float(low), float(high))


@dataclass(frozen=True)
class ClusterQuality:
    """How well a clustering recovers the declared true groups."""

    ari: float
    """Adjusted Rand index (1: identical partitions, about 0: chance)."""
    nmi: float
    """Normalised mutual information (0..1)."""
    pearson: float
    """The paper's Pearson correlation, generalised: r between each context's true-group
    indicators and their means over its cluster (the correlation ratio; equals |phi| for
    two clusters and two groups, 0 when every cluster has the population's group mix)."""


def cluster_quality(labels: np.ndarray, groups: np.ndarray) -> ClusterQuality:
    """ARI, NMI and the paper's Pearson correlation of cluster ``labels`` to true ``groups``."""
    labels, groups = np.asarray(labels), np.asarray(groups)
    onehot = (groups[:, None] == np.unique(groups)[None, :]).astype(np.float64)
    cluster_means = np.zeros_like(onehot)
    for label in np.unique(labels):
        rows = labels == label
        cluster_means[rows] = onehot[rows].mean(axis=0)
    # The cluster means are the least-squares fit of the indicators on the clusters, so
    # r = sqrt(between-cluster / total sum of squares).
    total = float(np.sum((onehot - onehot.mean(axis=0)) ** 2))
    between = float(np.sum((cluster_means - onehot.mean(axis=0)) ** 2))
    pearson = float(np.sqrt(between / total)) if total > 0 else 0.0
    return ClusterQuality(
        ari=float(adjusted_rand_score(groups, labels)),
        nmi=float(normalized_mutual_info_score(groups, labels)),
        pearson=pearson,
    )


def weighted_net_gain(
    differences: Sequence[ArrayLike],
    weights: Sequence[float],
    *,
    seed: int = 0,
    resamples: int = 10_000,
) -> PairedComparison:
    """The size-weighted sum of per-stratum mean differences, with a stratified paired
    bootstrap 95% interval (each stratum's episodes resampled within it) and the normal
    p-value of ``sum w_k mean_k`` from the strata's independent standard errors.

    Args:
        differences: per stratum (a split's child), its per-episode differences.
        weights: per stratum, its weight (a child's share of its parent's contexts).
    """
    if not differences:
        return PairedComparison(0.0, 1.0, 0.0, 0.0)
    rng = np.random.default_rng(seed)
    mean = 0.0
    var = 0.0
    boot = np.zeros(resamples)
    for d, w in zip(differences, weights, strict=True):
        x = np.asarray(d, dtype=np.float64)
        mean += w * float(x.mean())
        var += w**2 * (float(x.var(ddof=1)) / len(x) if len(x) > 1 else 0.0)
        boot += w * x[rng.integers(0, len(x), size=(resamples, len(x)))].mean(axis=1)
    low, high = np.percentile(boot, [2.5, 97.5])
    p = float(2 * stats.norm.sf(abs(mean) / np.sqrt(var))) if var > 0 else float(mean == 0)
    return PairedComparison(float(mean), p, float(low), float(high))


@dataclass(frozen=True)
class AggregateInterval:
    """An aggregate over tasks and seeds with its stratified-bootstrap 95% interval."""

    value: float
    low: float
    high: float
    n_tasks: int
    n_runs: int


def iqm(values: ArrayLike) -> float:
    """Interquartile mean: the mean of the middle 50% (rliable's recommended aggregate)."""
    return float(stats.trim_mean(np.asarray(values, dtype=np.float64), 0.25))


def stratified_bootstrap_iqm(
    runs_by_task: Sequence[Sequence[float]], *, resamples: int = 5000, seed: int = 0
) -> AggregateInterval:
    """IQM over every task's runs, with rliable's stratified bootstrap: each resample draws
    every task's runs (seeds) with replacement within the task, so no task drops out.

    Args:
        runs_by_task: one score per run (seed), grouped by task (setting).
    """
    tasks = [np.asarray(t, dtype=np.float64) for t in runs_by_task if len(t)]
    if not tasks:
        raise ValueError("no runs to aggregate")
    rng = np.random.default_rng(seed)
    draws = np.concatenate(
        [t[rng.integers(0, len(t), size=(resamples, len(t)))] for t in tasks], axis=1
    )
    boot = stats.trim_mean(draws, 0.25, axis=1)
    low, high = np.percentile(boot, [2.5, 97.5])
    all_runs = np.concatenate(tasks)
    return AggregateInterval(iqm(all_runs), float(low), float(high), len(tasks), len(all_runs))
