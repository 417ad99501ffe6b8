"""A split must pay (``tree.prune``): once a node's children are trained (all of their budget,
or the share ``tree.judge_at`` of it), each child's policy is compared with the alternative
on the child's own contexts, and a split that does not pay is undone.

The alternative (``tree.judge_against``) is the parent's policy as it stands, or, compute-
matched, the parent *continued*: its whole algorithm trained on, on all its contexts, for
as many env steps as its children spent by then (a node of role ``continuation``); with
``tree.continuations`` > 1, several, each with its own training seed, and the alternative is
the best of them on the children's episodes (:func:`best_alternative`: a split must beat
retraining's luck, not one draw of it; the pick on the same episodes only makes the test
stricter). Under ``judge_against: best`` the parent as it stands is a candidate beside its
continuations: a split must also beat not training on, which is the better alternative
where more training makes the learner worse. The comparison is the paired protocol's: a
seeded episode set on the child's contexts (stratified by true group when declared), played
by both policies with the same context and initial-state seed, tested with a two-sided
paired t-test. A child *beats* the alternative when its mean return is higher with p <
``tree.prune_alpha``.

The verdict (:func:`judge_split`, pure): under ``undo: whole`` the split pays when some
child is better than the alternative (``tree.keep_child``: it beats it with p <
``prune_alpha``, or its mean is ahead) and the net gain (the children's differences
weighted by their share of the contexts) is above 0 (above the continuations' spread under
``tree.noise_margin: spread``), by its point estimate or by the lower bound of its
stratified bootstrap interval (``tree.net_gain_test``); under ``undo: partial`` only the
children that are better are kept, the others count 0 in the net gain and their contexts go
back to the alternative (their leaf ``acts_with`` it). A split that does not pay is undone
whole: its children are kept in the store as ``pruned`` with their numbers
and the parent is a leaf again (acting with its continuation when there is one).

After the verdict (:func:`finish_judgement`): children judged early that are kept train
the rest of their budget; the continuation, when it now serves contexts, trains on them
with what the undone children did not spend (so an undone split costs its children's
judging share, not their whole budget). Which splits are ready to be judged is
:mod:`ctxtree.tree.schedule`'s answer; the comparisons run as Ray tasks while the tree's
other trials go on.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, replace
from typing import Any, NamedTuple

import numpy as np

from ctxtree.config import JobConfig
from ctxtree.config.tree import TreeConfig
from ctxtree.envs.contexts import ContextSet
from ctxtree.ray_session import on_this_node
from ctxtree.statistics import PairedComparison, paired_comparison, weighted_net_gain
from ctxtree.training.policy import GreedyPolicy
from ctxtree.training.rollout import Episode, episode_envs, paired_episode_set, run_episodes
from ctxtree.tree.node import NodeRecord, NodeStatus, Verdict
from ctxtree.tree.store import TreeState
from ctxtree.tree.trial import node_budget


class Alternative(NamedTuple):
    """A policy a split's children are judged against: the parent, or one continuation."""

    node_id: str
    checkpoint: str


@dataclass(frozen=True)
class ChildTest:
    """One child against its alternatives: the checkpoints and the child's episode set."""

    child_id: str
    child_checkpoint: str
    alternatives: tuple[Alternative, ...]
    family: str
    max_episode_steps: int | None
    contexts: dict
    """The child's contexts as a :class:`ContextSet` payload."""
    episodes: list[Episode]
    seed: int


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


def play_child_test(test: ChildTest) -> ChildRuns:
    """The child's and each alternative's returns on the child's episode set (a Ray task)."""
    import torch

    torch.set_num_threads(1)
    contexts = ContextSet.from_payload(test.contexts)
    envs = episode_envs(
        family=test.family, contexts=contexts, max_episode_steps=test.max_episode_steps
    )

    def returns(checkpoint: str) -> np.ndarray:
        act = GreedyPolicy.load(checkpoint).act
        return np.asarray(run_episodes(act, envs, test.episodes), dtype=np.float64)

    return ChildRuns(
        child=returns(test.child_checkpoint),
        alternatives={a.node_id: returns(a.checkpoint) for a in test.alternatives},
        seed=test.seed,
    )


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
    kids: list[NodeRecord], runs: dict[str, ChildRuns], *, parent_id: str
) -> AlternativeChoice:
    """The alternative with the highest return on the children's episodes, each child's
    mean weighted by its contexts: what the split must beat (``tree.continuations``,
    ``judge_against: best``). The spread is the continuations' alone (the parent, when a
    candidate, is not a draw of retraining)."""
    total = sum(k.n_contexts for k in kids)
    candidates = runs[kids[0].node_id].alternatives
    score = {
        alt: sum(k.n_contexts * float(runs[k.node_id].alternatives[alt].mean()) for k in kids)
        / total
        for alt in candidates
    }
    best = max(score, key=lambda alt: score[alt])
    retrained = [v for alt, v in score.items() if alt != parent_id]
    spread = max(retrained) - min(retrained) if len(retrained) > 1 else None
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
    if not kept:
        best = max(kids, key=lambda k: results[k.node_id].comparison.mean_difference)
        top = results[best.node_id].comparison
        how = f" with p < {alpha}" if tree.keep_child == "significant" else ""
        reason = (
            f"no child beat the {_alternative(tree)}{how} (best {best.node_id}: "
            f"{top.mean_difference:+.3g}, p {top.p_value:.3g})"
        )
    elif bound <= margin:
        kept = []
        beyond = f" beyond the continuations' spread {margin:.3g}" if margin else ""
        reason = (
            f"the children do not gain on this node's contexts{beyond} (net "
            f"{gain.mean_difference:+.3g} [{gain.ci_low:+.3g}, {gain.ci_high:+.3g}])"
        )
    else:
        reason = f"net gain {gain.mean_difference:+.3g} [{gain.ci_low:+.3g}, {gain.ci_high:+.3g}]"
    kept_ids = tuple(k.node_id for k in kept)
    undone = tuple(k.node_id for k in kids if k.node_id not in kept_ids)
    return SplitVerdict(kept=kept_ids, undone=undone, net_gain=gain, reason=reason)


def _pays(result: PairedComparison, tree: TreeConfig) -> bool:
    """A child counts as better than its alternative under ``tree.keep_child``."""
    if tree.keep_child == "ahead":
        return result.mean_difference > 0
    return beats_parent(result, tree.prune_alpha)


def _alternative(tree: TreeConfig) -> str:
    return {"continued": "continued parent", "best": "parent or its continuation"}.get(
        tree.judge_against, "parent"
    )


@dataclass(frozen=True)
class Judgement:
    """The episodes of one split's children and their alternatives, as Ray tasks."""

    parent_id: str
    comparisons: dict[str, Any]
    """child id -> the Ray object ref of its :class:`ChildRuns`."""

    def ready(self) -> bool:
        """Every comparison has finished (never blocks)."""
        import ray

        refs = list(self.comparisons.values())
        done, _ = ray.wait(refs, num_returns=len(refs), timeout=0)
        return len(done) == len(refs)


def start_judgement(
    job: JobConfig, contexts: ContextSet, parent: NodeRecord, state: TreeState
) -> Judgement:
    """Start comparing each child of ``parent`` with its alternatives (a Ray task per child).

    The tasks reserve no CPU: judging is the driver's work, like embedding and clustering,
    and runs beside the trials; with a CPU each it could wait for good behind the one ended
    trial's process that Tune keeps for the next trial (``reuse_actors``).
    """
    task = on_this_node(play_child_test, num_cpus=0)
    others = alternatives_of(job, parent, state)
    tests = [child_test(job, contexts, c, others) for c in state.children(parent.node_id)]
    return Judgement(parent.node_id, {t.child_id: task.remote(t) for t in tests})


def alternatives_of(
    job: JobConfig, parent: NodeRecord, state: TreeState
) -> tuple[Alternative, ...]:
    """What a split's children play against: its continuations, or the parent as it stands
    when there are none; both under ``judge_against: best``."""
    continued = state.continuations(parent.node_id)
    best = job.tree.judge_against == "best"
    candidates = [parent, *continued] if best or not continued else continued
    return tuple(Alternative(n.node_id, n.trained_checkpoint()) for n in candidates)


def alternative_of(parent: NodeRecord, state: TreeState) -> NodeRecord:
    """The node a split's children are judged against: its continuation (the best of them
    once judged), if any, unless the parent as it stands was the better one."""
    if parent.judged_against == parent.node_id:
        return parent
    return state.continuation(parent.node_id) or parent


def finish_judgement(job: JobConfig, state: TreeState, judgement: Judgement) -> SplitVerdict:
    """Record each child's comparison and apply the split's verdict (see the module doc)."""
    import ray

    refs = judgement.comparisons
    runs = dict(zip(refs, ray.get(list(refs.values())), strict=True))
    parent = state.nodes[judgement.parent_id]
    kids = state.children(parent.node_id)
    judged = judge_runs(job, parent.node_id, kids, runs)
    record_judgement(job, state, parent, judged)
    return judged.verdict


def record_judgement(
    job: JobConfig, state: TreeState, parent: NodeRecord, judged: SplitJudgement
) -> None:
    """Put a split's judgement on the record: the alternative, each child's comparison, and
    the verdict applied to the split's nodes."""
    parent.judged_against = judged.choice.node_id
    parent.continuation_spread = judged.choice.spread
    for kid in state.children(parent.node_id):
        record_result(kid, judged.results[kid.node_id].comparison)
    apply_verdict(job, state, parent, judged.verdict)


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
    choice = best_alternative(kids, runs, parent_id=parent_id)
    results = {k.node_id: child_result(runs[k.node_id], choice.node_id) for k in kids}
    seed = zlib.crc32(f"{job.training.seed}/{parent_id}/net".encode())
    margin = (choice.spread or 0.0) if job.tree.noise_margin == "spread" else 0.0
    verdict = judge_split(kids, results, job.tree, seed=seed, margin=margin)
    which = _which_alternative(job.tree, choice, len(runs[kids[0].node_id].alternatives))
    if which:
        verdict = replace(verdict, reason=f"{verdict.reason}; against {choice.node_id}, {which}")
    return SplitJudgement(choice, results, verdict)


def _which_alternative(tree: TreeConfig, choice: AlternativeChoice, candidates: int) -> str:
    """The verdict's note on which of several alternatives the split was judged against."""
    spread = f" (spread {choice.spread:.3g})" if choice.spread is not None else ""
    if tree.judge_against == "best":
        return f"the better of the parent as it stands and {candidates - 1} continuation(s){spread}"
    return f"the best of {candidates} continuations{spread}" if candidates > 1 else ""


def apply_verdict(
    job: JobConfig, state: TreeState, parent: NodeRecord, verdict: SplitVerdict
) -> None:
    """Keep, undo and re-plan the split's nodes as the verdict says."""
    kids = {k.node_id: k for k in state.children(parent.node_id)}
    actor = alternative_of(parent, state)
    parent.net_gain = verdict.net_gain.mean_difference
    parent.net_gain_low, parent.net_gain_high = verdict.net_gain.ci_low, verdict.net_gain.ci_high
    if not verdict.pays:
        parent.split = False
        parent.split_verdict, parent.verdict_reason = Verdict.UNDONE, verdict.reason
        parent.acts_with = actor.node_id if actor is not parent else None
        for kid in kids.values():
            kid.move_to(NodeStatus.PRUNED)
    else:
        parent.split_verdict, parent.verdict_reason = Verdict.KEPT, verdict.reason
        for node_id in verdict.undone:
            kid = kids[node_id]
            kid.split = False  # never expanded: its contexts go to the alternative
            kid.acts_with = actor.node_id
        for node_id in verdict.kept:
            _train_the_rest(job, kids[node_id])
    if actor is not parent:
        _continue(job, actor, [kids[i] for i in verdict.undone], whole=not verdict.pays)


def _train_the_rest(job: JobConfig, kid: NodeRecord) -> None:
    """A kept child judged before its full budget trains the rest of it."""
    if kid.env_steps < node_budget(job, kid.n_contexts):
        kid.move_to(NodeStatus.PENDING)
        kid.target_steps = None


def _continue(
    job: JobConfig, continuation: NodeRecord, undone: list[NodeRecord], *, whole: bool
) -> None:
    """The continuation serves the undone children's contexts (all of its parent's when the
    split is undone whole) and trains on them with what those children did not spend, the
    steps it spent while they were judged included."""
    if not undone:
        return
    if not whole:
        continuation.members = sorted(c for k in undone for c in k.members)
        continuation.n_contexts = len(continuation.members)
    unspent = sum(node_budget(job, k.n_contexts) - k.env_steps for k in undone)
    if unspent > continuation.env_steps:
        continuation.move_to(NodeStatus.PENDING)
        continuation.target_steps = unspent


def child_test(
    job: JobConfig, contexts: ContextSet, child: NodeRecord, alternatives: tuple[Alternative, ...]
) -> ChildTest:
    """A child's comparison with its alternatives: its own seeded paired episode set."""
    members = contexts.subset(child.members)
    seed = zlib.crc32(f"{job.training.seed}/{child.node_id}".encode())
    return ChildTest(
        child_id=child.node_id,
        child_checkpoint=child.trained_checkpoint(),
        alternatives=alternatives,
        family=job.env.family,
        max_episode_steps=job.env.max_episode_steps,
        contexts=members.to_payload(),
        episodes=paired_episode_set(
            members.ids, members.groups, episodes=job.tree.prune_episodes, seed=seed
        ),
        seed=seed,
    )


def record_result(child: NodeRecord, result: PairedComparison) -> None:
    """A judged child's comparison with its alternative, on the record."""
    child.vs_parent = result.mean_difference
    child.vs_parent_low, child.vs_parent_high = result.ci_low, result.ci_high
    child.vs_parent_p = result.p_value
    child.judged_steps = child.env_steps
