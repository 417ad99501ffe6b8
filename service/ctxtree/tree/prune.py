"""A split must pay (``tree.prune``): once a node's children are trained (all of their budget,
or the share ``tree.judge_at`` of it), each child's policy is compared with the alternative
on the child's own contexts, and a split that does not pay is undone.

The alternative (``tree.judge_against``) is the parent's policy as it stands, or, compute-
matched, the parent *continued*: its whole algorithm trained on, on all its contexts, for
as many env steps as its children spent by then (a node of role ``continuation``); with
``tree.continuations`` > 1, several, each with its own training seed; under ``judge_against:
best`` the parent as it stands is a candidate beside its continuations: a split must also
beat not training on, which is the better alternative where more training makes the learner
worse. The comparison is the paired protocol's: a seeded episode set on the child's contexts
(stratified by true group when declared), played by the child and every candidate with the
same context and initial-state seed (:func:`play_child_test`, a Ray task), tested with a
two-sided paired t-test. Which candidate the split is judged against and whether it pays is
:mod:`ctxtree.tree.verdict`'s answer. A split undone whole keeps its children in the store
as ``pruned`` with their numbers and the parent is a leaf again (acting with its
alternative); under ``undo: partial`` the losing children's leaves act with it.

With ``tree.probe_at`` a split is first *probed* at that share of its children's budget,
judged leniently (:func:`probe_rule`): one that fails is undone there, one that passes
trains on (children and continuations) to be judged in full at ``tree.judge_at``, so that a
split with nothing to gain costs its children's probe share only, while one whose gain shows
late is judged where it shows.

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
from ctxtree.envs.contexts import ContextSet
from ctxtree.ray_session import on_this_node
from ctxtree.statistics import PairedComparison
from ctxtree.training.policy import GreedyPolicy
from ctxtree.training.rollout import Episode, episode_envs, paired_episode_set, run_episodes
from ctxtree.tree.node import NodeRecord, NodeStatus, Verdict
from ctxtree.tree.store import TreeState
from ctxtree.tree.trial import node_budget
from ctxtree.tree.verdict import ChildRuns, SplitJudgement, SplitVerdict, judge_runs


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


def finish_judgement(job: JobConfig, state: TreeState, judgement: Judgement) -> str:
    """Record each child's comparison and apply the split's verdict, or its probe's
    (``tree.probe_at``; see the module doc); returns the outcome in one line."""
    import ray

    refs = judgement.comparisons
    runs = dict(zip(refs, ray.get(list(refs.values())), strict=True))
    parent = state.nodes[judgement.parent_id]
    kids = state.children(parent.node_id)
    if job.tree.probe_at is not None and parent.probe_gain is None:
        probed = judge_runs(probe_rule(job), parent.node_id, kids, runs)
        parent.probe_gain = probed.verdict.net_gain.mean_difference
        if probed.verdict.pays:
            train_on_after_probe(job, state, parent)
            return f"probe passed, training on to the judgement - {probed.verdict.reason}"
        at = f"at the probe ({job.tree.probe_at:g} of the children's budget)"
        record_judgement(job, state, parent, _prefixed(probed, at))
        return f"split undone {at} - {probed.verdict.reason}"
    judged = judge_runs(job, parent.node_id, kids, runs)
    record_judgement(job, state, parent, judged)
    return judged.verdict.summary()


def probe_rule(job: JobConfig) -> JobConfig:
    """The lenient rule of a probe: a split goes on when some child is ahead of the
    alternative and the net gain over all children is above 0 by its point estimate."""
    lenient = {
        "keep_child": "ahead",
        "net_gain_test": "point",
        "undo": "whole",
        "noise_margin": "none",
    }
    return job.model_copy(update={"tree": job.tree.model_copy(update=lenient)})


def _prefixed(judged: SplitJudgement, at: str) -> SplitJudgement:
    verdict = replace(judged.verdict, reason=f"{at}: {judged.verdict.reason}")
    return judged._replace(verdict=verdict)


def train_on_after_probe(job: JobConfig, state: TreeState, parent: NodeRecord) -> None:
    """A split that passed its probe: its children train on to ``tree.judge_at`` of their
    budget, and its continuations as far, to be judged again in full."""
    kids = state.children(parent.node_id)
    for kid in kids:
        kid.move_to(NodeStatus.PENDING)
        full = node_budget(job, kid.n_contexts)
        kid.target_steps = None if job.tree.judge_at >= 1 else round(job.tree.judge_at * full)
    for continued in state.continuations(parent.node_id):
        continued.move_to(NodeStatus.PENDING)
        continued.target_steps = judging_steps(job, kids)


def judging_steps(job: JobConfig, kids: list[NodeRecord]) -> int:
    """The env steps a split's continuation trains for its judgement: as many as the
    children train by then."""
    return sum(k.target_steps or node_budget(job, k.n_contexts) for k in kids)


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
