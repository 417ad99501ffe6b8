"""Evaluation statistics: the paper's composite value, Welch's test, and a paired protocol.

The paper (Section V) evaluates each cluster's policy on contexts drawn from its own cluster
and reports the composite as the size-weighted mean of the cluster values, with a standard
error from the weighted sum assuming independence; methods are compared with Welch's t-test.
The paired protocol evaluates every method on one common, stratified set of episodes
(context id and initial-state seed), so per-episode differences can be tested directly.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

from ctxtree.envs.base import CONTEXT, OBS, ContextualEnv


@dataclass(frozen=True)
class Estimate:
    """A mean with its standard error."""

    value: float
    se: float


def mean_se(returns: Sequence[float]) -> Estimate:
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


def paired_comparison(
    a: Sequence[float], b: Sequence[float], *, seed: int = 0, resamples: int = 10_000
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
class Episode:
    """One evaluation episode: which context, and the seed of its initial state."""

    context_id: int | None
    """None: the env draws the context at random, as in training."""
    seed: int


def paired_episode_set(
    context_ids: np.ndarray, groups: np.ndarray | None, *, episodes: int, seed: int
) -> list[Episode]:
    """A stratified, seeded set of episodes shared by every method.

    Episodes are split across strata (the true groups when declared, else one stratum) in
    proportion to their sizes, and within a stratum contexts are drawn without replacement
    (cycling when there are more episodes than contexts).
    """
    rng = np.random.default_rng(seed)
    labels = np.zeros(len(context_ids), dtype=object) if groups is None else groups
    strata = list(dict.fromkeys(labels.tolist()))
    sizes = np.array([np.sum(labels == s) for s in strata], dtype=np.float64)
    counts = np.floor(episodes * sizes / sizes.sum()).astype(int)
    counts[np.argsort(-(episodes * sizes / sizes.sum() - counts))[: episodes - counts.sum()]] += 1
    chosen: list[int] = []
    for stratum, count in zip(strata, counts, strict=True):
        members = context_ids[labels == stratum]
        order = np.concatenate([rng.permutation(members) for _ in range(-(-count // len(members)))])
        chosen += order[:count].tolist()
    seeds = rng.integers(0, 2**31 - 1, size=len(chosen))
    return [Episode(int(c), int(s)) for c, s in zip(chosen, seeds, strict=True)]


def run_episodes(
    act: Callable[[np.ndarray, np.ndarray], np.ndarray],
    envs: ContextualEnv | Sequence[ContextualEnv],
    episodes: Sequence[Episode],
) -> np.ndarray:
    """Undiscounted returns of greedy episodes, each pinned to its context and seed.

    With several envs, that many episodes run in lockstep and ``act`` gets them as one batch;
    each episode's trajectory depends only on its own context, seed and the policy, so the
    returns are those of running the episodes one by one.

    Args:
        act: batched ``act(obs, context)`` (B x ..., B x d) -> B actions.
        envs: one :class:`ctxtree.envs.ContextualEnv` or several identical ones (slots).
    """
    slots = [envs] if isinstance(envs, ContextualEnv) else list(envs)
    returns = np.zeros(len(episodes))
    queue = iter(range(len(episodes)))
    running: dict[int, tuple[int, dict]] = {}  # slot -> (episode index, last obs)

    def start(slot: int) -> None:
        i = next(queue, None)
        if i is None:
            return
        ep = episodes[i]
        pin = None if ep.context_id is None else {"context_id": ep.context_id}
        obs, _ = slots[slot].reset(seed=ep.seed, options=pin)
        running[slot] = (i, obs)

    for slot in range(len(slots)):
        start(slot)
    while running:
        order = list(running)
        obs = np.stack([running[k][1][OBS] for k in order])
        ctx = np.stack([running[k][1][CONTEXT] for k in order])
        actions = act(obs, ctx)
        for slot, action in zip(order, actions, strict=True):
            i = running.pop(slot)[0]
            nxt, reward, terminated, truncated, _ = slots[slot].step(action)
            returns[i] += reward
            if terminated or truncated:
                start(slot)
            else:
                running[slot] = (i, nxt)
    return returns
