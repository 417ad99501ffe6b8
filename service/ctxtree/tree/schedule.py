"""What the cluster tree can do next, read from the tree alone: nodes to train, splits to
judge, trained nodes to expand.

Algorithm 1's loop asks after every event (a trial ended, a judgement came back), so a
node's children start as soon as that node is expanded, whatever its siblings and cousins
are doing; and because the answer depends only on the stored tree, a resumed driver picks up
exactly where a killed one stopped. Under ``tree.prune`` a trained node waits for its
siblings: the split that made them is judged first, and the children of an undone split are
never expanded.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass

from ctxtree.tree.node import NodeRecord, NodeRole, NodeStatus
from ctxtree.tree.store import TreeState


@dataclass(frozen=True)
class TreeWork:
    """The steps the tree allows now."""

    train: list[NodeRecord]
    """Pending nodes without a live trial, largest first (the longest trials start first)."""
    judge: list[NodeRecord]
    """Parents whose children are all trained and not judged yet (``tree.prune``)."""
    expand: list[NodeRecord]
    """Trained nodes whose split is still to be decided."""


def next_work(state: TreeState, *, prune: bool, busy: Collection[str] = ()) -> TreeWork:
    """The tree's next steps; ``busy`` holds the nodes with a live trial or judgement."""
    train = [n for n in state.pending() if n.node_id not in busy]
    train.sort(key=lambda n: (-n.n_contexts, n.depth, n.node_id))
    judge = [
        p
        for p in state.nodes.values()
        if prune and p.node_id not in busy and _awaits_judgement(p, state)
    ]
    expand = [
        n
        for n in state.nodes.values()
        if n.status == NodeStatus.DONE
        and n.split is None
        and n.role == NodeRole.CLUSTER
        and _family_settled(n, state, prune)
    ]
    return TreeWork(train=train, judge=judge, expand=expand)


def tree_finished(state: TreeState, *, prune: bool) -> bool:
    """Nothing left to train, judge or expand."""
    work = next_work(state, prune=prune)
    return not (work.train or work.judge or work.expand)


def _awaits_judgement(parent: NodeRecord, state: TreeState) -> bool:
    """A split whose children (and continuations, if any) are trained for their judgement,
    and at least one child not compared yet."""
    kids = state.children(parent.node_id)
    continuations = state.continuations(parent.node_id)
    return bool(
        parent.split
        and kids
        and all(k.status == NodeStatus.DONE for k in kids)
        and any(k.vs_parent is None for k in kids)
        and all(c.status == NodeStatus.DONE for c in continuations)
    )


def _family_settled(node: NodeRecord, state: TreeState, prune: bool) -> bool:
    """A trained node may be expanded: it is the root, pruning is off, or its split has been
    judged (or cannot be: a sibling failed)."""
    if node.parent_id is None or not prune:
        return True
    kids = state.children(node.parent_id)
    if all(k.vs_parent is not None for k in kids):
        return True  # judged (kept children may still train the rest of their budget)
    if any(k.status == NodeStatus.PENDING for k in kids):
        return False
    if any(k.status == NodeStatus.FAILED for k in kids):
        return True
    return all(k.vs_parent is not None for k in kids)
