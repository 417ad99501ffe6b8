"""One node of the cluster tree: its record, the phases it goes through, and the Parquet
schema of ``nodes.parquet``, derived from the record.

A node's lifecycle, in one place (:data:`TRANSITIONS`): it is made *pending*; its trial makes
it *done* (trained) or *failed*; a done node is made pending again to train on (a kept child
judged early trains the rest of its budget, a continuation the budget its undone siblings
left), or *pruned* when the split that made it is undone whole. A done cluster node is then
*expanded*: the split rule decides (:attr:`NodeRecord.split`, with its reason); a split is
later *judged* (:attr:`NodeRecord.split_verdict`, with the verdict's reason), and a judged
child is kept or acts with its parent's alternative (:attr:`NodeRecord.acts_with`).
"""

from __future__ import annotations

import types
import typing
from dataclasses import dataclass, field, fields
from enum import StrEnum
from typing import Any

import pyarrow as pa


class NodeStatus(StrEnum):
    """Where a node's training stands: waiting for its trial, trained, its trial failed,
    or trained and then pruned (its parent's split did not pay; see :mod:`ctxtree.tree.prune`)."""

    PENDING = "pending"
    DONE = "done"
    FAILED = "failed"
    PRUNED = "pruned"


TRANSITIONS: dict[NodeStatus, frozenset[NodeStatus]] = {
    NodeStatus.PENDING: frozenset({NodeStatus.DONE, NodeStatus.FAILED}),
    NodeStatus.DONE: frozenset({NodeStatus.PENDING, NodeStatus.PRUNED}),
    NodeStatus.FAILED: frozenset(),
    NodeStatus.PRUNED: frozenset(),
}
"""The status changes a node may make: trained or failed; trained on, or pruned."""


class IllegalTransition(ValueError):
    """A status change that :data:`TRANSITIONS` does not allow."""


class NodeRole(StrEnum):
    """What a node's policy is for: a cluster of the tree, or its parent *continued* on the
    parent's contexts for the env steps the children spend (the compute-matched alternative
    a split is judged against, ``tree.judge_against: continued``; never part of the tree)."""

    CLUSTER = "cluster"
    CONTINUATION = "continuation"


class Verdict(StrEnum):
    """The prune test's verdict on a split (:mod:`ctxtree.tree.prune`): kept (children that
    did not pay may still act with the alternative), or undone whole."""

    KEPT = "kept"
    UNDONE = "undone"


def _arrow(arrow_type: pa.DataType) -> dict[str, Any]:
    """Field metadata: store this field with ``arrow_type`` (else derived from its type)."""
    return {"arrow": arrow_type}


NOT_STORED = {"stored": False}
"""Field metadata: the field is not a column of ``nodes.parquet``."""


@dataclass
class NodeRecord:
    """One node of the tree, as stored in ``nodes.parquet`` (members in ``members.parquet``).

    Change :attr:`status` through :meth:`move_to` only.
    """

    node_id: str
    parent_id: str | None
    depth: int = field(metadata=_arrow(pa.int32()))
    algorithm: str
    status: NodeStatus = NodeStatus.PENDING
    n_contexts: int = 0
    env_steps: int = 0
    wall_s: float = 0.0
    checkpoint: str | None = None
    split: bool | None = None
    """The split in effect: None until expanded; True: the rule split it and the split
    stands; False: a leaf (by the rule, or its split undone, :attr:`split_verdict`)."""
    split_reason: str | None = None
    """Why the split rule split the node or made it a leaf (its own words, never amended)."""
    rule_value: float | None = None
    k: int | None = field(default=None, metadata=_arrow(pa.int32()))
    k_silhouette: float | None = None
    node_silhouette: float | None = None
    """Mean silhouette of this node's members in the partition that created it."""
    final_return: float | None = None
    error: str | None = None
    trial_start: float | None = None
    trial_end: float | None = None
    ray_node_id: str | None = None
    """The Ray node the node's trial ran on."""
    centroid: list[float] | None = field(default=None, metadata=_arrow(pa.list_(pa.float32())))
    """This node's centre in its parent's embedding space (routing of unseen contexts)."""
    vs_parent: float | None = None
    """Mean return of this node's policy minus its parent's, on this node's contexts
    (paired episodes; ``tree.prune``), with the 95% interval and the paired p-value."""
    vs_parent_low: float | None = None
    vs_parent_high: float | None = None
    vs_parent_p: float | None = None
    role: NodeRole = NodeRole.CLUSTER
    target_steps: int | None = None
    """Env steps this node trains to in its current stage (None: its full budget); a child
    judged early trains ``tree.judge_at`` (or ``tree.probe_at``) of its budget first."""
    start_steps: int = 0
    """Env steps already in the checkpoint the node starts from and not its own (a
    continuation restores its parent's whole algorithm)."""
    judged_steps: int | None = None
    """This node's env steps when the split that made it was judged."""
    probe_gain: float | None = None
    """A split probed early (``tree.probe_at``): its net gain's point estimate there (the
    split trained on to its judgement when it was above 0, and was undone there when not)."""
    seed: int | None = None
    """The training seed of this node's trial when not ``training.seed`` (a split's second
    and later continuations, each with its own luck)."""
    judged_against: str | None = None
    """The node this node's split was judged against: itself as it stands, or the best of
    its continuations on the children's episodes."""
    continuation_spread: float | None = None
    """Under ``tree.continuations`` > 1: the best continuation's return on the children's
    episodes (size-weighted) minus the worst's, what retraining alone moved."""
    acts_with: str | None = None
    """A leaf whose contexts went back to its parent: the node whose policy acts for them
    (the parent's continuation; partial or whole undo of a split)."""
    net_gain: float | None = None
    """A judged split's gain on this node's contexts: the size-weighted mean, over the kept
    children, of child minus alternative (undone children count 0), with its 95% interval."""
    net_gain_low: float | None = None
    net_gain_high: float | None = None
    checkpoint_sha256: str | None = None
    """SHA-256 over the checkpoint's files when it was recorded (ctxtree.integrity)."""
    split_verdict: Verdict | None = None
    """The prune test's verdict on this node's split (None: not judged, or runs before
    verdicts were recorded apart, whose :attr:`split_reason` holds them as text)."""
    verdict_reason: str | None = None
    """Why the split was kept or undone (the net gain and its interval, or the rule)."""
    members: list[int] = field(default_factory=list, repr=False, metadata=NOT_STORED)

    def move_to(self, status: NodeStatus) -> None:
        """Change the node's status as :data:`TRANSITIONS` allows.

        Raises:
            IllegalTransition: the change is not allowed (naming the node and both phases).
        """
        if status not in TRANSITIONS[self.status]:
            raise IllegalTransition(
                f"node {self.node_id}: {self.status} -> {status} is not a status change a "
                f"node makes (from {self.status}: {sorted(TRANSITIONS[self.status]) or 'none'})"
            )
        self.status = status

    def trained_checkpoint(self) -> str:
        """The checkpoint of a trained node.

        Raises:
            ValueError: the node has not been trained (no checkpoint).
        """
        if self.checkpoint is None:
            raise ValueError(f"node {self.node_id} has no checkpoint (status {self.status})")
        return self.checkpoint

    def decision(self) -> str:
        """What was decided for this node, in words (tree views, status, the server)."""
        if self.role == NodeRole.CONTINUATION:
            return f"the continuation of node {self.parent_id} (its split's alternative)"
        if self.acts_with is not None and self.split_verdict is None:
            return f"undone: its contexts go to node {self.acts_with}"
        text = self.split_reason or ""
        if self.split_verdict == Verdict.UNDONE:
            return f"split undone, {self.verdict_reason}; was: {text}"
        if self.split_verdict == Verdict.KEPT:
            return f"{text}; kept: {self.verdict_reason}"
        return text


def continuation_id(node_id: str, index: int = 1) -> str:
    """The id of a node's continuation number ``index`` (the first is ``<id>.c``)."""
    return f"{node_id}.c" if index == 1 else f"{node_id}.c{index}"


_ARROW_TYPES: dict[Any, pa.DataType] = {
    str: pa.string(),
    int: pa.int64(),
    float: pa.float64(),
    bool: pa.bool_(),
    NodeStatus: pa.string(),
    NodeRole: pa.string(),
    Verdict: pa.string(),
}


def _arrow_type(annotation: Any) -> pa.DataType:
    """The Arrow type of a field's annotation (``X | None`` stored as a nullable ``X``)."""
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if isinstance(annotation, types.UnionType) and len(args) == 1:
        annotation = args[0]
    if annotation not in _ARROW_TYPES:
        raise TypeError(f"no Arrow type for {annotation!r}: give the field arrow metadata")
    return _ARROW_TYPES[annotation]


def _node_schema() -> pa.Schema:
    hints = typing.get_type_hints(NodeRecord)
    return pa.schema(
        [
            (f.name, f.metadata.get("arrow") or _arrow_type(hints[f.name]))
            for f in fields(NodeRecord)
            if f.metadata.get("stored", True)
        ]
    )


NODE_SCHEMA = _node_schema()
"""``nodes.parquet``: one column per stored field of :class:`NodeRecord`, in its order."""
