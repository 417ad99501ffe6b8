"""The report's figures (matplotlib, Agg): context scatter (Figs. 5/6), training curves
(Fig. 7), the cluster tree, per-group returns by method, and each method's difference from
the fair F1 base."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.ticker import FuncFormatter, MaxNLocator

from ctxtree.envs.contexts import ContextSet
from ctxtree.experiments.answer import Difference
from ctxtree.experiments.curves import clean_history, majority_group
from ctxtree.experiments.methods import MethodName
from ctxtree.statistics import signed
from ctxtree.tree.node import NodeRecord, NodeRole, NodeStatus
from ctxtree.tree.store import TreeState

MARKERS = "os^Dv<>P*X"
FAMILY_COLOURS = {
    "algo1": "black",
    "base": "tab:blue",
    "direct": "tab:orange",
    "oracle": "tab:green",
    "base_fair": "tab:purple",
}
"""One colour per method family; the F1-critic baselines are dashed."""
DPI = 110


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _xy(contexts: ContextSet) -> tuple[np.ndarray, np.ndarray, str, str]:
    """The first two context features (one feature: against the context id)."""
    x = contexts.observed
    names = contexts.feature_names
    if x.shape[1] == 1:
        return contexts.ids.astype(float), x[:, 0], "context id", names[0]
    return x[:, 0], x[:, 1], names[0], names[1]


def context_scatter(contexts: ContextSet, assignments: dict[str, np.ndarray], path: Path) -> Path:
    """One panel per clustering: contexts coloured by cluster, true groups as markers.

    Args:
        assignments: panel title -> cluster key per context (in ``contexts`` order).
    """
    xs, ys, xname, yname = _xy(contexts)
    groups = contexts.groups if contexts.groups is not None else np.full(len(contexts), "all")
    glabels = list(dict.fromkeys(groups.tolist()))
    fig, axes = plt.subplots(1, len(assignments), figsize=(5 * len(assignments), 4.2))
    for ax, (title, keys) in zip(np.atleast_1d(axes), assignments.items(), strict=True):
        ckeys = list(dict.fromkeys(keys.tolist()))
        for ci, key in enumerate(ckeys):
            for gi, g in enumerate(glabels):
                rows = (keys == key) & (groups == g)
                if rows.any():
                    ax.scatter(
                        xs[rows],
                        ys[rows],
                        s=22,
                        color=f"C{ci % 10}",
                        marker=MARKERS[gi % len(MARKERS)],
                        alpha=0.8,
                        label=f"{key} / {g}",
                    )
        ax.set(title=title, xlabel=xname, ylabel=yname)
        ax.legend(fontsize=7, title="cluster / true group", title_fontsize=7)
    return _save(fig, path)


def _steps(x: float, _pos: object = None) -> str:
    """Env steps as people read them: 0, 500, 20k, 1.5M."""
    if abs(x) >= 1e6:
        return f"{x / 1e6:.3g}M"
    if abs(x) >= 1e3:
        return f"{x / 1e3:.3g}k"
    return f"{x:.3g}"


def _steps_axis(ax) -> None:
    ax.xaxis.set_major_locator(MaxNLocator(5))
    ax.xaxis.set_major_formatter(FuncFormatter(_steps))
    ax.set_xlabel("env steps per policy")
    ax.grid(alpha=0.3)


def training_curves(
    histories: dict[str, pd.DataFrame], path: Path, *, labels: dict[str, str] | None = None
) -> Path:
    """Return against env steps for every trained policy, one panel per group of policies.

    Args:
        histories: panel title -> history rows (node_id, env_steps, return_mean).
        labels: node id -> legend entry (default: the node id).
    """
    labels = labels or {}
    fig, axes = plt.subplots(1, len(histories), figsize=(5.5 * len(histories), 4), squeeze=False)
    for ax, (title, df) in zip(axes[0], histories.items(), strict=True):
        for node_id, g in clean_history(df).groupby("node_id"):
            style = "--" if str(node_id).startswith("base_fair") else "-"  # shares base's start
            name = labels.get(str(node_id), str(node_id))
            ax.plot(g["env_steps"], g["return_mean"], style, label=name, lw=1.4)
        ax.set(title=title, ylabel="mean training return")
        _steps_axis(ax)
        ax.legend(fontsize=7)
    return _save(fig, path)


def method_curves(
    curves: pd.DataFrame,
    path: Path,
    *,
    title: str,
    labels: dict[str, str],
    marks: dict[str, float] | None = None,
) -> Path:
    """Each method's learning curve: the mean over seeds, with the seeds' range as a band.

    Args:
        curves: rows of :func:`ctxtree.experiments.curves.method_curves` (one algorithm).
        labels: method name -> legend entry.
        marks: vertical lines, name -> env steps (the budget, where pi_base flattens).
    """
    fig, ax = plt.subplots(figsize=(7.5, 4.4))
    for method, g in curves.groupby("method", sort=False):
        by_step = g.groupby("env_steps")["return_mean"]
        mean, low, high = by_step.mean(), by_step.min(), by_step.max()
        name = MethodName.parse(str(method))
        colour = FAMILY_COLOURS[name.family]
        style = "-" if name.family == "algo1" or name.critic == "f0" else "--"
        width = 2.4 if name.family == "algo1" else 1.4
        ax.plot(mean.index, mean.to_numpy(), style, color=colour, lw=width, label=labels[method])
        if g["seed"].nunique() > 1:
            ax.fill_between(mean.index, low.to_numpy(), high.to_numpy(), alpha=0.12, color=colour)
    for (mark, x), style in zip((marks or {}).items(), (":", "-."), strict=False):
        ax.axvline(x, color="0.3", ls=style, lw=1, label=f"{mark} ({_steps(x)})")
    seeds = curves["seed"].nunique()
    band = f"band: range over {seeds} seeds" if seeds > 1 else "one seed"
    ax.set(title=f"{title} ({band})", ylabel="mean training return (final policies)")
    _steps_axis(ax)
    ax.legend(fontsize=7)
    return _save(fig, path)


def _kids(state: TreeState, node_id: str) -> list[str]:
    """Every child drawn under a node, pruned ones included."""
    return sorted(n.node_id for n in state.nodes.values() if n.parent_id == node_id)


def _layout(state: TreeState) -> dict[str, tuple[float, float]]:
    """Leaves spread along x in id order, each parent above the mean of its children."""
    pos: dict[str, tuple[float, float]] = {}
    leaves = sorted(n.node_id for n in state.nodes.values() if not _kids(state, n.node_id))
    for i, leaf in enumerate(leaves):
        pos[leaf] = (float(i), -float(state.nodes[leaf].depth))
    for node in sorted(state.nodes.values(), key=lambda n: -n.depth):
        kids = _kids(state, node.node_id)
        if kids:
            pos[node.node_id] = (float(np.mean([pos[k][0] for k in kids])), -float(node.depth))
    return pos


def _box_text(node: NodeRecord, contexts: ContextSet | None) -> str:
    """A node's box: id (root), contexts, majority true group, return, split and prune test."""
    ret = "-" if node.final_return is None else f"{node.final_return:.1f}"
    what = "root" if node.parent_id is None else f"node {node.node_id}"
    text = f"{what}\n{node.n_contexts} contexts"
    group = None if contexts is None else majority_group(node, contexts)
    if group is not None:
        text += f"\n{group}"
    text += f"\nreturn {ret}"
    if node.split:
        text += f"\nsplit K={node.k}"
    if node.vs_parent is not None:
        text += f"\nvs parent {signed(node.vs_parent)} (p {node.vs_parent_p:.2g})"
    if node.role == NodeRole.CONTINUATION:
        text += "\nCONTINUED PARENT"
    elif node.status == NodeStatus.PRUNED:
        text += "\nPRUNED"
    if node.acts_with:
        text += f"\nacts with {node.acts_with}"
    return text


def tree_drawing(state: TreeState, path: Path, *, contexts: ContextSet | None = None) -> Path:
    """Boxes for nodes (id, contexts, majority true group where ``contexts`` has groups, final
    return, split, test against the parent), lines for edges; pruned nodes grey, dashed."""
    pos = _layout(state)
    width = max(4.0, 2.4 * len({x for x, _ in pos.values()}))
    depth = max(n.depth for n in state.nodes.values())
    fig, ax = plt.subplots(figsize=(width, 1.8 + 1.8 * depth))
    for node in state.nodes.values():
        if node.parent_id:
            (x0, y0), (x1, y1) = pos[node.parent_id], pos[node.node_id]
            dashed = node.status == NodeStatus.PRUNED or node.role == NodeRole.CONTINUATION
            ax.plot([x0, x1], [y0, y1], "--" if dashed else "-", color="0.5", lw=1, zorder=1)
    for node in state.nodes.values():
        text = _box_text(node, contexts)
        colour = {NodeStatus.DONE: "#dbeafe", NodeStatus.FAILED: "#fecaca"}.get(
            node.status, "#f3f4f6"
        )
        ax.text(
            *pos[node.node_id],
            text,
            ha="center",
            va="center",
            fontsize=8,
            zorder=2,
            bbox={"boxstyle": "round", "fc": colour, "ec": "0.4"},
        )
    xs = [p[0] for p in pos.values()]
    ax.set_xlim(min(xs) - 0.7, max(xs) + 0.7)
    ax.set_ylim(-depth - 0.6, 0.6)
    ax.axis("off")
    return _save(fig, path)


def group_bars(groups: pd.DataFrame, path: Path, *, title: str) -> Path:
    """Mean return per true group (columns) for each method (rows), as grouped bars."""
    values = groups.set_index("method")
    fig, ax = plt.subplots(figsize=(1.6 + 1.4 * len(values) * max(1, values.shape[1]) / 2, 3.8))
    width = 0.8 / max(1, values.shape[1])
    for j, col in enumerate(values.columns):
        ax.bar(np.arange(len(values)) + j * width, values[col], width, label=str(col))
    ax.set_xticks(np.arange(len(values)) + 0.4 - width / 2, values.index, rotation=20)
    ax.set(title=title, ylabel="mean return (paired protocol)")
    ax.legend(fontsize=8, title="true group")
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, path)


def difference_plot(rows: list[tuple[str, list[Difference]]], path: Path, *, title: str) -> Path:
    """Each row's difference from the fair F1 base: mean and 95% interval over seeds (bar),
    each seed a grey dot; algo1's rows say how many seeds were significant wins and losses.

    Args:
        rows: (row label, that row's differences) in order; a row per method of one
            comparison, or one algo1 row per setting.
    """
    flat = [(name, d) for name, ds in rows for d in ds]
    fig, ax = plt.subplots(figsize=(7.5, 0.9 + 0.42 * len(flat)))
    for y, (_, d) in enumerate(flat):
        lo = d.mean - d.low if not np.isnan(d.low) else 0.0
        hi = d.high - d.mean if not np.isnan(d.high) else 0.0
        colour = "black" if d.method == "algo1" else "tab:grey"
        ax.errorbar(d.mean, y, xerr=[[lo], [hi]], fmt="o", color=colour, capsize=4, ms=6)
        ax.scatter(d.per_seed, [y + 0.18] * len(d.per_seed), s=12, color="tab:grey", zorder=3)
        if d.wins is not None and d.losses is not None:
            ax.annotate(
                f"{d.wins} up / {d.losses} down",
                (d.mean, y + 0.42),
                fontsize=7,
                ha="center",
                color=(
                    "tab:green"
                    if d.wins > d.losses
                    else "tab:red"
                    if d.losses > d.wins
                    else "tab:grey"
                ),
            )
    ax.axvline(0, color="tab:red", lw=1, ls="--")
    ax.set_yticks(range(len(flat)), [name for name, _ in flat], fontsize=8)
    ax.invert_yaxis()
    ax.set(title=title, xlabel="difference from the fair F1 base (return; 95% over seeds)")
    ax.grid(axis="x", alpha=0.3)
    return _save(fig, path)
