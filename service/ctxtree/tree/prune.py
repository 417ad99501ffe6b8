"""A split must pay (``tree.prune``): once a node's children are trained, each child's
policy is compared with its parent's on the child's own contexts, and a split in which no
child is better is undone.

The comparison is the paired protocol's: a seeded episode set on the child's contexts
(stratified by true group when declared), played by both policies with the same context and
initial-state seed, tested with a two-sided paired t-test. A child *beats* its parent when
its mean return is higher with p < ``tree.prune_alpha``. When none does, the children are kept
in the store with status ``pruned`` and their numbers, and the parent is a leaf again (the
composite routes its contexts to it; its children are never expanded).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

from ctxtree.config import JobConfig
from ctxtree.envs.contexts import ContextSet
from ctxtree.ray_session import on_this_node
from ctxtree.statistics import PairedComparison, paired_comparison
from ctxtree.training.policy import GreedyPolicy
from ctxtree.training.rollout import Episode, episode_envs, paired_episode_set, run_episodes
from ctxtree.tree.store import NodeRecord, NodeStatus, TreeState


@dataclass(frozen=True)
class ChildTest:
    """One child against its parent: both checkpoints and the child's episode set."""

    child_id: str
    child_checkpoint: str
    parent_checkpoint: str
    family: str
    max_episode_steps: int | None
    contexts: dict
    """The child's contexts as a :class:`ContextSet` payload."""
    episodes: list[Episode]
    seed: int


def compare_with_parent(test: ChildTest) -> PairedComparison:
    """Child minus parent return on the child's episode set (runs in a Ray task)."""
    import torch

    torch.set_num_threads(1)
    contexts = ContextSet.from_payload(test.contexts)
    envs = episode_envs(
        family=test.family, contexts=contexts, max_episode_steps=test.max_episode_steps
    )
    child = run_episodes(GreedyPolicy.load(test.child_checkpoint).act, envs, test.episodes)
    parent = run_episodes(GreedyPolicy.load(test.parent_checkpoint).act, envs, test.episodes)
    return paired_comparison(child, parent, seed=test.seed)


def beats_parent(result: PairedComparison, alpha: float) -> bool:
    """A child beats its parent: higher mean return, paired p below ``alpha``."""
    return result.mean_difference > 0 and result.p_value < alpha


def judged_parents(level: list[NodeRecord], state: TreeState) -> list[NodeRecord]:
    """Parents of ``level`` whose split is to be judged: every child trained, none pruned."""
    parents = dict.fromkeys(n.parent_id for n in level if n.parent_id is not None)
    out = []
    for pid in parents:
        parent = state.nodes[pid]
        kids = state.children(pid)
        if parent.split and kids and all(k.status == NodeStatus.DONE for k in kids):
            out.append(parent)
    return out


def prune_level(
    job: JobConfig, contexts: ContextSet, level: list[NodeRecord], state: TreeState
) -> list[str]:
    """Judge the splits that made ``level``; undo those that did not pay.

    Returns:
        The ids of the parents whose split was undone.
    """
    import ray

    parents = judged_parents(level, state) if job.tree.prune else []
    tests = [_child_test(job, contexts, p, c) for p in parents for c in state.children(p.node_id)]
    if not tests:
        return []
    task = on_this_node(compare_with_parent)
    results = dict(
        zip([t.child_id for t in tests], ray.get([task.remote(t) for t in tests]), strict=True)
    )
    undone = []
    for parent in parents:
        kids = state.children(parent.node_id)
        for kid in kids:
            _record(kid, results[kid.node_id])
        if not any(beats_parent(results[k.node_id], job.tree.prune_alpha) for k in kids):
            _undo(parent, kids, alpha=job.tree.prune_alpha)
            undone.append(parent.node_id)
    return undone


def _child_test(
    job: JobConfig, contexts: ContextSet, parent: NodeRecord, child: NodeRecord
) -> ChildTest:
    members = contexts.subset(child.members)
    seed = zlib.crc32(f"{job.training.seed}/{child.node_id}".encode())
    return ChildTest(
        child_id=child.node_id,
        child_checkpoint=child.trained_checkpoint(),
        parent_checkpoint=parent.trained_checkpoint(),
        family=job.env.family,
        max_episode_steps=job.env.max_episode_steps,
        contexts=members.to_payload(),
        episodes=paired_episode_set(
            members.ids, members.groups, episodes=job.tree.prune_episodes, seed=seed
        ),
        seed=seed,
    )


def _record(child: NodeRecord, result: PairedComparison) -> None:
    child.vs_parent = result.mean_difference
    child.vs_parent_low, child.vs_parent_high = result.ci_low, result.ci_high
    child.vs_parent_p = result.p_value


def _undo(parent: NodeRecord, kids: list[NodeRecord], *, alpha: float) -> None:
    """The parent is a leaf again; its children stay in the store as pruned."""
    best = max(kids, key=lambda k: k.vs_parent or float("-inf"))
    parent.split = False
    parent.split_reason = (
        f"split undone, no child beat this node with p < {alpha} (best {best.node_id}: "
        f"{best.vs_parent:+.3g}, p {best.vs_parent_p:.3g}); was: {parent.split_reason}"
    )
    for kid in kids:
        kid.status = NodeStatus.PRUNED
