"""The prune decisions of a tree as report text: each judged split, its children against the
alternative, kept or undone, and the net gain it was decided on."""

from __future__ import annotations

import pandas as pd

from ctxtree.experiments.markdown import md_table
from ctxtree.statistics import signed, signed_interval
from ctxtree.tree.node import NodeRecord, NodeRole, NodeStatus
from ctxtree.tree.store import TreeState
from ctxtree.tree.verdict import net_gain


def prune_summary(state: TreeState) -> str:
    """Each judged split (tree.prune): its children against the alternative, kept or undone,
    each split's net gain, and the env steps the undone children spent."""
    judged = [n for n in state.nodes.values() if n.vs_parent is not None]
    if not judged:
        return ""
    rows = [
        {
            "child": n.node_id,
            "parent": n.parent_id,
            "contexts": n.n_contexts,
            "judged at (env steps)": n.judged_steps,
            "child - alternative": n.vs_parent,
            "95% CI": f"[{n.vs_parent_low:,.3g}, {n.vs_parent_high:,.3g}]",
            "p": n.vs_parent_p,
            "split": _fate(n),
        }
        for n in sorted(judged, key=lambda n: n.node_id)
    ]
    text = (
        "Splits judged against their alternative (the parent as it stands, or continued for "
        "the children's env steps; paired episodes on the child's contexts):\n\n"
    )
    text += md_table(pd.DataFrame(rows))
    text += "\n\nNet gain of each judged split (children's differences weighted by contexts): "
    text += "; ".join(_net_gain_text(state, p, judged) for p in sorted(_parents(judged))) + "."
    undone = [n for n in judged if _fate(n) != "kept"]
    if undone:
        parents = sorted({n.parent_id for n in undone if n.parent_id})
        text += (
            f"\n\nUndone: {len(undone)} child(ren) of {len(parents)} split(s) "
            f"({', '.join(parents)}); their {sum(n.env_steps for n in undone):,} env steps "
            "were spent without being used."
        )
    return text


def _parents(judged: list[NodeRecord]) -> set[str]:
    return {n.parent_id for n in judged if n.parent_id}


def _fate(node: NodeRecord) -> str:
    """What a judged child became: kept, or undone (whole split, or this child alone)."""
    if node.status == NodeStatus.PRUNED:
        return "undone"
    return f"undone (acts with {node.acts_with})" if node.acts_with else "kept"


def _net_gain_text(state: TreeState, parent_id: str, judged: list[NodeRecord]) -> str:
    parent = state.nodes[parent_id]
    if parent.net_gain is None:  # judged before the net gain was stored
        return f"{parent_id}: {signed(net_gain([n for n in judged if n.parent_id == parent_id]))}"
    luck = ""
    if parent.continuation_spread is not None:
        luck = (
            f" against {parent.judged_against}, the best continuation (spread "
            f"{parent.continuation_spread:,.3g})"
        )
    return (
        f"{parent_id}: "
        f"{signed_interval(parent.net_gain, parent.net_gain_low, parent.net_gain_high)}{luck}"
        f"{_probe_text(parent)}"
    )


def _probe_text(parent: NodeRecord) -> str:
    """Where a probed split (``tree.probe_at``) was decided: at its probe, or in full after
    passing it with the probe's net gain."""
    if parent.probe_gain is None:
        return ""
    if (parent.verdict_reason or "").startswith("at the probe"):
        return " (at the probe)"
    return f" (after its probe, passed at {signed(parent.probe_gain)})"


def spend_row(state: TreeState) -> dict[str, int]:
    """What a tree spent, how much of it went to children judged and then undone, and to
    continuations that act for no context: the spare ones of ``tree.continuations`` and
    the one a split was judged against when all its children were kept (the cost of
    judging a split that paid)."""
    judged = [n for n in state.nodes.values() if n.vs_parent is not None]
    undone = [n for n in judged if _fate(n) != "kept"]
    actors = {n.acts_with for n in state.nodes.values() if n.acts_with}
    unused = [
        n
        for n in state.nodes.values()
        if n.role == NodeRole.CONTINUATION and n.node_id not in actors
    ]
    return {
        "tree_env_steps": sum(n.env_steps for n in state.nodes.values()),
        "undone_env_steps": sum(n.env_steps for n in undone),
        "unused_continuation_env_steps": sum(n.env_steps for n in unused),
        "judged_children": len(judged),
        "undone_children": len(undone),
    }
