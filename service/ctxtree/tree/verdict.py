"""The verdict on a judged split from its children's and alternatives' returns (pure: no
Ray, nothing recorded; :mod:`ctxtree.tree.prune` plays the episodes and applies it, and
``scripts/rejudge.py`` replays stored splits with it).

The alternative (:func:`best_alternative`) is the candidate with the highest return on the
children's episodes, each child's mean weighted by its contexts: the best of several
continuations (a split must beat retraining's luck, not one draw of it; the pick on the same
episodes only makes the test stricter), or under ``judge_against: best`` the parent as it
stands where it is significantly ahead of that continuation. A child *beats* the alternative
when its mean return is higher with paired p < ``tree.prune_alpha``.

The verdict (:func:`judge_split`): under ``undo: whole`` the split pays when some child is
better than the alternative (``tree.keep_child``: it beats it with p < ``prune_alpha``, or
its mean is ahead) and the net gain (the children's differences weighted by their share of
the contexts) is above 0 (above the continuations' spread under ``tree.noise_margin:
spread``), by its point estimate or by the lower bound of its stratified bootstrap interval
(``tree.net_gain_test``); under ``undo: partial`` only the children that are better are
kept, the others count 0 in the net gain and their contexts go back to the alternative. A
split that does not pay is undone whole.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from ctxtree.config import JobConfig
from ctxtree.config.tree import TreeConfig
from ctxtree.statistics import (
    PairedComparison,
    paired_comparison,
    signed,
    signed_interval,
    weighted_net_gain,
)
from ctxtree.tree.node import NodeRecord


@dataclass(frozen=True)
class ChildRuns:
    """The returns of a child and of each alternative on the child's episode set."""

    child: np.ndarray
    alternatives: dict[str, np.ndarray]
    """Alternative node id -> its returns, episode by episode as the child's."""
    seed: int


@dataclass(frozen=True)
class ChildResult:
    """A child minus its alternative on the child's episode set."""

    comparison: PairedComparison
    differences: np.ndarray
    """Per episode, the child's return minus the alternative's."""


def child_result(runs: ChildRuns, alternative: str) -> ChildResult:
    """The child minus one of its alternatives, paired by episode."""
    child, other = runs.child, runs.alternatives[alternative]
    return ChildResult(
        comparison=paired_comparison(child.tolist(), other.tolist(), seed=runs.seed),
        differences=child - other,
    )


class AlternativeChoice(NamedTuple):
    """Which alternative a split is judged against, and how far apart the candidates were."""

    node_id: str
    spread: float | None
    """Best minus worst candidate's size-weighted mean return (None: one candidate)."""


def best_alternative(
    kids: list[NodeRecord], runs: dict[str, ChildRuns], *, parent_id: str, seed: int = 0
) -> AlternativeChoice:
    """What the split must beat: the continuation with the highest return on the children's
    episodes (each child's mean weighted by its contexts; the best of several under
    ``tree.continuations``), or the parent as it stands when it is a candidate
    (``judge_against: best``) and ahead of that continuation with the 95% interval of the
    weighted difference above 0 (``seed``: its bootstrap's). A pick by the point estimate
    alone would take noise for a difference where the two are close. The spread is the
    continuations' alone (the parent is not a draw of retraining)."""
    total = sum(k.n_contexts for k in kids)
    candidates = runs[kids[0].node_id].alternatives
    score = {
        alt: sum(k.n_contexts * float(runs[k.node_id].alternatives[alt].mean()) for k in kids)
        / total
        for alt in candidates
    }
    retrained = {alt: v for alt, v in score.items() if alt != parent_id}
    if not retrained:
        return AlternativeChoice(parent_id, None)
    best = max(retrained, key=lambda alt: retrained[alt])
    spread = max(retrained.values()) - min(retrained.values()) if len(retrained) > 1 else None
    if parent_id in score:
        ahead = weighted_net_gain(
            [
                runs[k.node_id].alternatives[parent_id] - runs[k.node_id].alternatives[best]
                for k in kids
            ],
            [k.n_contexts / total for k in kids],
            seed=seed,
        )
        best = parent_id if ahead.ci_low > 0 else best
    return AlternativeChoice(best, spread)


def beats_parent(result: PairedComparison, alpha: float) -> bool:
    """A child beats its alternative: higher mean return, paired p below ``alpha``."""
    return result.mean_difference > 0 and result.p_value < alpha


def net_gain(kids: list[NodeRecord]) -> float:
    """The split's gain on its parent's contexts: each child's recorded difference from the
    alternative (``vs_parent``), weighted by the child's share of the contexts."""
    total = sum(k.n_contexts for k in kids)
    return sum(k.n_contexts * (k.vs_parent or 0.0) for k in kids) / total


@dataclass(frozen=True)
class SplitVerdict:
    """What a judged split keeps: the children that stay, those undone, and why."""

    kept: tuple[str, ...]
    undone: tuple[str, ...]
    net_gain: PairedComparison
    """The net gain of the children kept (undone ones count 0); of all children when none
    would be kept (what keeping the split whole would have gained)."""
    reason: str

    @property
    def pays(self) -> bool:
        return bool(self.kept)

    def summary(self) -> str:
        """One line: kept, kept in part, or undone, and why."""
        if not self.pays:
            return f"split undone - {self.reason}"
        part = f" (undone: {', '.join(self.undone)})" if self.undone else ""
        return f"split kept{part} - {self.reason}"


def judge_split(
    kids: list[NodeRecord],
    results: dict[str, ChildResult],
    tree: TreeConfig,
    *,
    seed: int = 0,
    margin: float = 0.0,
) -> SplitVerdict:
    """The verdict on one split from its children's comparisons (see the module doc).

    Args:
        margin: what the net gain's bound must exceed (the continuations' spread under
            ``tree.noise_margin: spread``; else 0).
    """
    alpha = tree.prune_alpha
    better = {k.node_id for k in kids if _pays(results[k.node_id].comparison, tree)}
    if tree.undo == "partial":
        kept = [k for k in kids if k.node_id in better]
    else:
        kept = list(kids) if better else []
    total = sum(k.n_contexts for k in kids)
    counted = kept or kids
    gain = weighted_net_gain(
        [results[k.node_id].differences for k in counted],
        [k.n_contexts / total for k in counted],
        seed=seed,
    )
    bound = gain.mean_difference if tree.net_gain_test == "point" else gain.ci_low
    net = signed_interval(gain.mean_difference, gain.ci_low, gain.ci_high)
    if not kept:
        best = max(kids, key=lambda k: results[k.node_id].comparison.mean_difference)
        top = results[best.node_id].comparison
        how = f" with p < {alpha}" if tree.keep_child == "significant" else ""
        reason = (
            f"no child beat the {_alternative(tree)}{how} (best {best.node_id}: "
            f"{signed(top.mean_difference)}, p {top.p_value:.3g})"
        )
    elif bound <= margin:
        kept = []
        beyond = f" beyond the continuations' spread {margin:.3g}" if margin else ""
        reason = f"the children do not gain on this node's contexts{beyond} (net {net})"
    else:
        reason = f"net gain {net}"
    kept_ids = tuple(k.node_id for k in kept)
    undone = tuple(k.node_id for k in kids if k.node_id not in kept_ids)
    return SplitVerdict(kept=kept_ids, undone=undone, net_gain=gain, reason=reason)


def _pays(result: PairedComparison, tree: TreeConfig) -> bool:
    """A child counts as better than its alternative under ``tree.keep_child``."""
    if tree.keep_child == "ahead":
        return result.mean_difference > 0
    return beats_parent(result, tree.prune_alpha)


def _alternative(tree: TreeConfig) -> str:
    return {"continued": "continued parent", "best": "alternative"}.get(
        tree.judge_against, "parent"
    )


class SplitJudgement(NamedTuple):
    """A split's judgement from its episodes: the alternative, each child's result, the
    verdict."""

    choice: AlternativeChoice
    results: dict[str, ChildResult]
    verdict: SplitVerdict


def judge_runs(
    job: JobConfig, parent_id: str, kids: list[NodeRecord], runs: dict[str, ChildRuns]
) -> SplitJudgement:
    """The verdict on a split from its children's and alternatives' returns (pure: nothing
    is recorded; ``scripts/rejudge.py`` replays stored splits with it)."""
    choice = best_alternative(
        kids,
        runs,
        parent_id=parent_id,
        seed=zlib.crc32(f"{job.training.seed}/{parent_id}/alt".encode()),
    )
    results = {k.node_id: child_result(runs[k.node_id], choice.node_id) for k in kids}
    seed = zlib.crc32(f"{job.training.seed}/{parent_id}/net".encode())
    margin = (choice.spread or 0.0) if job.tree.noise_margin == "spread" else 0.0
    verdict = judge_split(kids, results, job.tree, seed=seed, margin=margin)
    which = _which_alternative(
        job.tree, choice, len(runs[kids[0].node_id].alternatives), parent_id=parent_id
    )
    if which:
        verdict = replace(verdict, reason=f"{verdict.reason}; against {choice.node_id}, {which}")
    return SplitJudgement(choice, results, verdict)


def _which_alternative(
    tree: TreeConfig, choice: AlternativeChoice, candidates: int, *, parent_id: str
) -> str:
    """The verdict's note on which of several alternatives the split was judged against."""
    spread = f" (spread {choice.spread:.3g})" if choice.spread is not None else ""
    continued = "continuation" if candidates == 2 else f"best of {candidates - 1} continuations"
    if tree.judge_against == "best" and choice.node_id == parent_id:
        return f"the parent as it stands, significantly ahead of its {continued}{spread}"
    if tree.judge_against == "best":
        return f"its {continued}, the parent as it stands not significantly ahead{spread}"
    return f"the best of {candidates} continuations{spread}" if candidates > 1 else ""
