"""A split must pay (``tree.prune``): once a node's children are trained, each child's
policy is compared with its parent's on the child's own contexts, and a split that does not
pay is undone.

The comparison is the paired protocol's: a seeded episode set on the child's contexts
(stratified by true group when declared), played by both policies with the same context and
initial-state seed, tested with a two-sided paired t-test. A child *beats* its parent when
its mean return is higher with p < ``tree.prune_alpha``. A split *pays* when some child beats
the parent and the children together do better than the parent on the parent's contexts (the
children's differences weighted by their contexts, the split's net gain, above 0): one child
a little better and a sibling much worse is a loss for the composite, and is undone too.
When a split does not pay, the children are kept in the store with status ``pruned`` and
their numbers, and the parent is a leaf again (the composite routes its contexts to it; its
children are never expanded). Which splits are
ready to be judged is :mod:`ctxtree.tree.schedule`'s answer; the comparisons run as Ray
tasks while the tree's other trials go on.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import Any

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


def net_gain(kids: list[NodeRecord]) -> float:
    """The split's gain on its parent's contexts: each child's recorded difference from the
    parent (``vs_parent``), weighted by the child's share of the contexts."""
    total = sum(k.n_contexts for k in kids)
    return sum(k.n_contexts * (k.vs_parent or 0.0) for k in kids) / total


def split_pays(kids: list[NodeRecord], results: dict[str, PairedComparison], alpha: float) -> bool:
    """A split is kept: some child beats its parent and the net gain (of the recorded
    differences) is above 0."""
    return any(beats_parent(results[k.node_id], alpha) for k in kids) and net_gain(kids) > 0


@dataclass(frozen=True)
class Judgement:
    """The comparisons of one split's children with their parent, running as Ray tasks."""

    parent_id: str
    comparisons: dict[str, Any]
    """child id -> the Ray object ref of its :class:`PairedComparison`."""

    def ready(self) -> bool:
        """Every comparison has finished (never blocks)."""
        import ray

        refs = list(self.comparisons.values())
        done, _ = ray.wait(refs, num_returns=len(refs), timeout=0)
        return len(done) == len(refs)


def start_judgement(
    job: JobConfig, contexts: ContextSet, parent: NodeRecord, state: TreeState
) -> Judgement:
    """Start comparing each child of ``parent`` with it (one Ray task per child).

    The tasks reserve no CPU: judging is the driver's work, like embedding and clustering,
    and runs beside the trials; with a CPU each it could wait for good behind the one ended
    trial's process that Tune keeps for the next trial (``reuse_actors``).
    """
    task = on_this_node(compare_with_parent, num_cpus=0)
    tests = [_child_test(job, contexts, parent, c) for c in state.children(parent.node_id)]
    return Judgement(parent.node_id, {t.child_id: task.remote(t) for t in tests})


def finish_judgement(job: JobConfig, state: TreeState, judgement: Judgement) -> bool:
    """Record each child's comparison; undo the split when it does not pay.

    Returns:
        Whether the split was undone.
    """
    import ray

    refs = judgement.comparisons
    results = dict(zip(refs, ray.get(list(refs.values())), strict=True))
    parent = state.nodes[judgement.parent_id]
    kids = state.children(parent.node_id)
    for kid in kids:
        _record(kid, results[kid.node_id])
    if split_pays(kids, results, job.tree.prune_alpha):
        return False
    _undo(parent, kids, reason=_why_undone(kids, results, job.tree.prune_alpha))
    return True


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


def _why_undone(kids: list[NodeRecord], results: dict[str, PairedComparison], alpha: float) -> str:
    """Why a split does not pay, in the words of the tree store's ``split_reason``."""
    if any(beats_parent(results[k.node_id], alpha) for k in kids):
        net = net_gain(kids)
        return f"the children together lose on this node's contexts (net {net:+.3g})"
    best = max(kids, key=lambda k: results[k.node_id].mean_difference)
    top = results[best.node_id]
    return (
        f"no child beat this node with p < {alpha} (best {best.node_id}: "
        f"{top.mean_difference:+.3g}, p {top.p_value:.3g})"
    )


def _undo(parent: NodeRecord, kids: list[NodeRecord], *, reason: str) -> None:
    """The parent is a leaf again; its children stay in the store as pruned."""
    parent.split = False
    parent.split_reason = f"split undone, {reason}; was: {parent.split_reason}"
    for kid in kids:
        kid.status = NodeStatus.PRUNED
