"""Learning curves from the stored training histories: what each node is called in a legend,
each method's curve per seed, and the budget at which a curve flattens.

A method's curve is the contexts-weighted mean training return of its final policies (the
tree's leaves, the direct clusters, the oracle's groups; one policy for the base methods)
against env steps per policy, on a common grid; a node's ``history.parquet`` rows with no
finished episode (NaN return) are dropped, not drawn as gaps.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pandas as pd

from ctxtree.envs.contexts import ContextSet
from ctxtree.experiments.baselines import method_of_node
from ctxtree.run_dir import RunDir
from ctxtree.tree.node import NodeRecord, NodeStatus
from ctxtree.tree.store import TreeState, TreeStore

GRID = 50
"""Points of the common env-step grid a method's curves are interpolated on."""


def majority_group(node: NodeRecord, contexts: ContextSet) -> str | None:
    """The node's most common true group with its share ("100% low_g"); None without groups."""
    if contexts.groups is None or not node.members:
        return None
    group_of = dict(zip(contexts.ids.tolist(), contexts.groups.tolist(), strict=True))
    top, count = Counter(group_of[c] for c in node.members).most_common(1)[0]
    return f"{count / len(node.members):.0%} {top}"


def node_label(node: NodeRecord, contexts: ContextSet, *, name: str | None = None) -> str:
    """A legend entry: what the node is (root / cluster size / majority true group)."""
    what = name or ("root" if node.parent_id is None and node.node_id == "0" else node.node_id)
    text = f"{what}: {node.n_contexts} ctx"
    group = majority_group(node, contexts)
    if group is not None:
        text += f", {group}"
    if node.status == NodeStatus.PRUNED:
        text += " (pruned)"
    return text


def tree_labels(state: TreeState, contexts: ContextSet, *, baselines: bool = False) -> dict:
    """node id -> legend entry for every node of a tree (or of a baselines directory)."""
    out = {}
    for node in state.nodes.values():
        name = method_of_node(node.node_id).label if baselines else None
        if baselines and "." in node.node_id:
            name = f"{name} {node.node_id.split('.')[-1]}"
        out[node.node_id] = node_label(node, contexts, name=name)
    return out


def clean_history(history: pd.DataFrame) -> pd.DataFrame:
    """Rows with a finished-episode return, in env-step order per node."""
    if history.empty:
        return history
    ok = history[np.isfinite(history["return_mean"].astype(float))]
    return ok.sort_values(["node_id", "env_steps"])


def _weighted_curve(history: pd.DataFrame, sizes: dict[str, int], grid: np.ndarray) -> np.ndarray:
    """Contexts-weighted mean of the policies' curves on ``grid`` (NaN beyond a curve)."""
    total, weight = np.zeros(len(grid)), np.zeros(len(grid))
    for node_id, g in history.groupby("node_id"):
        if node_id not in sizes or len(g) == 0:
            continue
        x, y = g["env_steps"].to_numpy(float), g["return_mean"].to_numpy(float)
        inside = (grid >= x[0]) & (grid <= x[-1])
        total[inside] += sizes[node_id] * np.interp(grid[inside], x, y)
        weight[inside] += sizes[node_id]
    with np.errstate(invalid="ignore"):
        return np.where(weight > 0, total / np.maximum(weight, 1), np.nan)


def method_curves(run_dir: str, methods: list[str], cells: list[str]) -> pd.DataFrame:
    """One row per (method, algorithm, seed, grid point): the method's learning curve, on a
    grid shared by the method's seeds (so that they can be averaged point by point).

    Args:
        methods: method names (``ctxtree.experiments.methods``) to draw.
        cells: finished cells (``<algorithm>-seed<s>``).
    """
    run, rows = RunDir(run_dir), []
    for method in methods:
        parts = {cell: _method_history(run.cell(cell), method) for cell in cells}
        parts = {c: p for c, p in parts.items() if not p[1].empty}
        if not parts:
            continue
        end = min(h.groupby("node_id")["env_steps"].max().min() for _, h in parts.values())
        grid = np.linspace(0, end, GRID)
        for cell, (sizes, history) in parts.items():
            algorithm, seed = cell.rsplit("-seed", 1)
            curve = _weighted_curve(history, sizes, grid)
            rows += [
                {"method": method, "algorithm": algorithm, "seed": int(seed), "env_steps": x}
                | {"return_mean": y}
                for x, y in zip(grid, curve, strict=True)
                if np.isfinite(y)
            ]
    return pd.DataFrame(rows)


def _method_history(cell: RunDir, method: str) -> tuple[dict[str, int], pd.DataFrame]:
    """The final policies (id -> contexts) of one method in a cell, and their histories."""
    sub = "algo1" if method == "algo1" else "baselines"
    store = TreeStore(cell.child(sub))
    if not store.has_tree():
        return {}, pd.DataFrame()
    state = store.read_tree()
    if method == "algo1":
        nodes = state.leaves()
    else:
        nodes = [n for n in state.nodes.values() if method_of_node(n.node_id).name == method]
    history = clean_history(pd.DataFrame(state.history))
    if history.empty:
        return {}, history
    sizes = {n.node_id: n.n_contexts for n in nodes}
    return sizes, history[history["node_id"].isin(list(sizes))]


def flattening_budget(env_steps: np.ndarray, returns: np.ndarray, *, share: float = 0.9) -> float:
    """The env steps at which a learning curve has made ``share`` of its total gain.

    The curve is smoothed with a running mean over a tenth of its points; its gain is the
    best smoothed value minus the first; the budget is the first point at or above
    ``first + share * gain``. A curve that never improves flattens at its first point.
    """
    x, y = np.asarray(env_steps, float), np.asarray(returns, float)
    window = max(1, len(y) // 10)
    smooth = np.convolve(y, np.ones(window) / window, mode="valid")
    xs = x[window - 1 :]
    gain = smooth.max() - smooth[0]
    if gain <= 0:
        return float(xs[0])
    return float(xs[np.argmax(smooth >= smooth[0] + share * gain)])


def converged_budget(run_dir: str, *, share: float = 0.9, step: int = 10_000) -> int:
    """The budget a comparison should train with: where pi_base's mean learning curve (over
    seeds, the later of its F0 and F1 critics) has made ``share`` of its gain, rounded up to
    ``step`` env steps. ``run_dir`` is a pilot experiment that trained ``base``/``base-f1``
    well past that point (``scripts/reproduce.sh`` runs one per env family).

    Raises:
        ValueError: the run has no finished base curve.
    """
    from ctxtree.experiments.analysis import load_experiment

    data = load_experiment(run_dir)
    curves = method_curves(run_dir, ["base", "base-f1"], data.cells)
    if curves.empty:
        raise ValueError(f"{run_dir}: no finished pi_base learning curve")
    points = []
    for _, c in curves.groupby("method"):
        mean = c.groupby("env_steps")["return_mean"].mean()
        points.append(flattening_budget(mean.index.to_numpy(), mean.to_numpy(), share=share))
    return int(-(-max(points) // step) * step)
