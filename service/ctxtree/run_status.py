"""``ctxtree status``: where a run stands, from its Parquet tree and Tune's live trial files.

Nodes stored as done or failed are read from ``nodes.parquet``; a pending node whose Tune
trial has reported is *running*, with the env steps and return of its latest report (read
from the trial's ``result.json`` under ``<run_dir>/tune/``), so the command is
useful while a job runs, locally or from any machine that sees the run directory.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass
from typing import TextIO

import pyarrow.fs as pafs

from ctxtree.run_dir import JOB_FILE, RunDir
from ctxtree.tree.node import NodeStatus
from ctxtree.tree.store import TreeStore


@dataclass(frozen=True)
class NodeReport:
    """One node's state for ``ctxtree status``."""

    node_id: str
    status: str
    contexts: int
    env_steps: int
    best_return: float | None
    detail: str


def _live_reports(store: TreeStore) -> dict[str, dict]:
    """node id -> latest trial report in the run's Tune experiments (empty if none yet)."""
    tune_dir = store.run.child("tune")
    selector = pafs.FileSelector(tune_dir.root, recursive=True, allow_not_found=True)
    reports: dict[str, dict] = {}
    for info in tune_dir.fs.get_file_info(selector):
        if not info.path.endswith("/result.json"):
            continue
        with tune_dir.fs.open_input_stream(info.path) as src:
            lines = [ln for ln in src.read().decode().splitlines() if ln.strip()]
        rows = [json.loads(ln) for ln in lines]
        if not rows or "node_id" not in rows[-1]:
            continue
        best = max((r.get("return_mean", -math.inf) for r in rows), default=None)
        latest = reports.get(rows[-1]["node_id"])
        if latest is None or rows[-1].get("now", 0) >= latest.get("now", 0):
            reports[rows[-1]["node_id"]] = {**rows[-1], "best_return": best}
    return reports


def run_status(run_dir: str) -> list[NodeReport]:
    """Every stored node with its status: done, failed, running (trial reporting) or pending."""
    store = TreeStore(run_dir)
    state = store.read_tree()
    best: dict[str, float] = {}
    for row in state.history:
        value = row["return_mean"]
        if value is not None and math.isfinite(value):
            best[row["node_id"]] = max(best.get(row["node_id"], -math.inf), value)
    live = _live_reports(store) if state.pending() else {}
    out = []
    for node in sorted(state.nodes.values(), key=lambda n: (n.depth, n.node_id)):
        if node.status == NodeStatus.PENDING and node.node_id in live:
            r = live[node.node_id]
            out.append(
                NodeReport(
                    node.node_id,
                    "running",
                    node.n_contexts,
                    int(r.get("env_steps", 0)),
                    r.get("best_return"),
                    f"iteration {int(r.get('iteration', 0))}",
                )
            )
            continue
        detail = node.error or node.decision()
        out.append(
            NodeReport(
                node.node_id,
                str(node.status),
                node.n_contexts,
                node.env_steps,
                best.get(node.node_id),
                detail,
            )
        )
    return out


def experiment_status(run_dir: str) -> list[NodeReport]:
    """Every cell's tree and baseline nodes (``<cell>/<part>/<node>``) and its evaluation."""
    from ctxtree.experiments.runner import cells_of

    run = RunDir(run_dir)
    out = []
    for cell in cells_of(run.read_job()):
        base = run.cell(cell.name)
        for part in ("algo1", "baselines"):
            if TreeStore(base.child(part)).has_tree():
                out += [
                    NodeReport(**{**asdict(r), "node_id": f"{cell.name}/{part}/{r.node_id}"})
                    for r in run_status(base.child(part).uri)
                ]
        done = run.cell_done(cell.name)
        out.append(
            NodeReport(f"{cell.name}/evaluation", "done" if done else "pending", 0, 0, None, "")
        )
    return out


def status_rows(run_dir: str) -> list[NodeReport]:
    """Every node's (and for an experiment every cell part's) state, as it is now."""
    store = TreeStore(run_dir)
    tree = store.has_tree() or not store.run.exists(JOB_FILE)
    return run_status(run_dir) if tree else experiment_status(run_dir)


def finished(rows: list[NodeReport]) -> bool:
    """Whether nothing is left to run (every row done, failed or pruned)."""
    return bool(rows) and not any(r.status in ("pending", "running") for r in rows)


def render_status(run_dir: str, *, as_json: bool = False) -> str:
    """The status table (or JSON lines) for a run directory (a tree or an experiment)."""
    return render_rows(run_dir, status_rows(run_dir), as_json=as_json)


def watch_status(run_dir: str, *, interval: float, stream: TextIO, redraw: bool) -> None:
    """Print the status every ``interval`` seconds until the run has finished.

    On a terminal (``redraw``) the table is redrawn in place; otherwise (a log, a pipe) it
    is printed again only when it changed, under the time it was read.
    """
    shown = None
    while True:
        rows = status_rows(run_dir)
        table = render_rows(run_dir, rows, as_json=False)
        if redraw:
            stream.write(f"\x1b[H\x1b[J{time.strftime('%H:%M:%S')}  {run_dir}\n{table}\n")
        elif table != shown:
            stream.write(f"-- {time.strftime('%H:%M:%S')}\n{table}\n")
        stream.flush()
        shown = table
        if finished(rows):
            return
        time.sleep(interval)


def render_rows(run_dir: str, rows: list[NodeReport], *, as_json: bool) -> str:
    """The status table (or JSON lines) of ``rows``."""
    if as_json:
        return "\n".join(json.dumps(asdict(r)) for r in rows)
    if not rows:
        return f"{run_dir}: no tree stored yet"
    width = max(12, 2 + max(len(r.node_id) for r in rows))
    lines = [
        f"{'node':<{width}}{'status':<10}{'contexts':>9}{'env steps':>11}{'best return':>13}"
        "  detail"
    ]
    for r in rows:
        best = f"{r.best_return:.2f}" if r.best_return is not None else "-"
        lines.append(
            f"{r.node_id:<{width}}{r.status:<10}{r.contexts:>9}{r.env_steps:>11}{best:>13}"
            f"  {r.detail}"
        )
    counts = {
        s: sum(r.status == s for r in rows)
        for s in ("done", "running", "pending", "failed", "pruned")
    }
    lines.append(
        ", ".join(f"{v} {k}" for k, v in counts.items())
        + f"; {sum(r.env_steps for r in rows)} env steps so far"
    )
    return "\n".join(lines)


def trained_nodes(run_dir: str) -> int:
    """How many policies a run (a tree, or every cell of an experiment) has trained so far."""
    run = RunDir(run_dir)
    if not run.exists(JOB_FILE):
        return 0
    tree = TreeStore(run).has_tree()
    reports = run_status(run_dir) if tree else experiment_status(run_dir)
    return sum(r.status in ("done", "pruned") for r in reports)
