"""``ctxtree tree``: a run's cluster tree as text a person can read in a terminal."""

from __future__ import annotations

import math

from ctxtree.statistics import signed
from ctxtree.tree.node import NodeRecord, NodeRole, NodeStatus
from ctxtree.tree.store import TreeState, TreeStore


def _vs_parent(node: NodeRecord) -> str:
    if node.vs_parent is None:
        return ""
    return (
        f" [vs parent {signed(node.vs_parent)} ({signed(node.vs_parent_low)}, "
        f"{signed(node.vs_parent_high)}), p {node.vs_parent_p:.3g}]"
    )


def _line(node: NodeRecord) -> str:
    ret = node.final_return
    ret_s = f"{ret:9.2f}" if ret is not None and math.isfinite(ret) else "        -"
    if node.role == NodeRole.CONTINUATION:
        what = f"continuation of {node.parent_id} ({node.status})"
    elif node.status == NodeStatus.PRUNED:
        what = "pruned"
    elif node.status != NodeStatus.DONE:
        what = node.status + (f": {node.error}" if node.error else "")
    elif node.split:
        what = f"split K={node.k}: {node.decision()}"
    else:
        what = f"leaf: {node.decision()}"
    what += _vs_parent(node)
    if node.net_gain is not None:
        low, high = node.net_gain_low, node.net_gain_high
        what += f" [net gain {signed(node.net_gain)} ({signed(low)}, {signed(high)})]"
    return f"{node.n_contexts:6d} ctx  {node.env_steps:8d} steps  return {ret_s}  {what}"


def _walk(state: TreeState, node: NodeRecord, prefix: str, last: bool, out: list[str]) -> None:
    branch = "" if node.parent_id is None else ("└─ " if last else "├─ ")
    label = f"{prefix}{branch}{node.node_id}"
    out.append(f"{label:<24}{_line(node)}")
    # pruned children are shown (marked) under the node they were split from
    children = sorted(
        (n for n in state.nodes.values() if n.parent_id == node.node_id), key=lambda n: n.node_id
    )
    deeper = prefix + ("" if node.parent_id is None else ("   " if last else "│  "))
    for i, child in enumerate(children):
        _walk(state, child, deeper, i == len(children) - 1, out)


def render_tree(run_dir: str) -> str:
    """The stored tree, one node a line: id, size, env steps, return, split decision."""
    state = TreeStore(run_dir).read_tree()
    roots = [n for n in state.nodes.values() if n.parent_id is None]
    if not roots:
        return f"{run_dir}: no tree stored yet"
    out = [f"{'node':<24}{'contexts':>10}  {'env steps':>14}  {'return':>14}  decision"]
    for root in roots:
        _walk(state, root, "", True, out)
    leaves = state.leaves()
    pruned = state.pruned()
    out.append(
        f"{len(state.tree_nodes())} nodes, {len(leaves)} leaves"
        + (f", {len(pruned)} pruned" if pruned else "")
        + f", {sum(n.env_steps for n in state.nodes.values())} env steps in all"
    )
    return "\n".join(out)
