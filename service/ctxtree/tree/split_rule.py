"""Algorithm 1's stopping criterion: whether a trained node splits, and why.

The node is clustered first (:meth:`ctxtree.tree.algorithm1.Algorithm1.cluster`) whatever
the rule, so a leaf still records the K and silhouette its best partition had.
"""

from __future__ import annotations

from dataclasses import dataclass

from ctxtree.config.tree import TreeConfig
from ctxtree.tree.clustering import Partition


@dataclass(frozen=True)
class SplitDecision:
    """Whether a node splits, why, the value the rule computed, and the partition used."""

    split: bool
    reason: str
    rule_value: float | None
    partition: Partition | None


def decide_split(
    *,
    partition: Partition | None,
    node_silhouette: float | None,
    depth: int,
    tree: TreeConfig,
) -> SplitDecision:
    """Apply Algorithm 1's stopping criterion to one trained node.

    Args:
        partition: the best partition of phi_c of the node's members, from the node's own
            trained critic (:func:`~ctxtree.tree.clustering.partition`); None: none admissible.
        node_silhouette: the node's silhouette in the partition that created it (None: root).
        depth: the node's depth (root 0).
    """
    if depth >= tree.max_depth:
        return SplitDecision(False, f"max depth {tree.max_depth} reached", None, None)
    part = partition
    if tree.rule == "paper":
        value = node_silhouette
        if value is not None and value >= tree.epsilon:
            return SplitDecision(
                False, f"silhouette {value:.3f} >= epsilon {tree.epsilon}", value, part
            )
        why = (
            "root is always a candidate"
            if value is None
            else (f"silhouette {value:.3f} < epsilon {tree.epsilon}")
        )
    else:
        value = None if part is None else part.silhouette
        if value is not None and value < tree.threshold:
            return SplitDecision(
                False, f"best silhouette {value:.3f} < threshold {tree.threshold}", value, part
            )
        why = "" if value is None else f"best silhouette {value:.3f} >= threshold {tree.threshold}"
    if part is None:
        return SplitDecision(
            False,
            f"no partition with every cluster >= {tree.min_cluster_size} contexts",
            value,
            None,
        )
    return SplitDecision(True, f"{why}: K={part.k} (silhouette {part.silhouette:.3f})", value, part)
