"""A live view of a growing tree, for a terminal: one progress bar per training node (env
steps of its budget, return, ETA), then the starting, pending, judging and judged nodes; redrawn in
place under the progress lines (:func:`ctxtree.console.live`) as trials report. Where stderr
is not a terminal the run prints its plain timestamped lines instead.
"""

from __future__ import annotations

import logging
import math
import sys
import time
from dataclasses import dataclass
from typing import Any

from ray.tune import Callback

from ctxtree import console
from ctxtree.tree.algorithm1 import Algorithm1
from ctxtree.tree.node import NodeStatus

BAR = 24
REDRAW_S = 0.25
"""The view is redrawn at most this often (trials report many times a second)."""


@dataclass
class NodeProgress:
    """What one training node reported last."""

    node_id: str
    env_steps: int
    budget: int
    return_mean: float
    first_steps: int
    first_at: float
    at: float

    def eta_s(self) -> float | None:
        """Seconds to the budget at the rate since the first report (None: no rate yet)."""
        rate = (self.env_steps - self.first_steps) / max(self.at - self.first_at, 1e-9)
        if self.env_steps <= self.first_steps or rate <= 0:
            return None
        return max(0.0, (self.budget - self.env_steps) / rate)


def _clock(seconds: float | None) -> str:
    if seconds is None:
        return "-:--"
    minutes, secs = divmod(round(seconds), 60)
    return f"{minutes}:{secs:02d}"


def bar_line(p: NodeProgress) -> str:
    """``0.1  [#########-----]  40,000 / 100,000 env steps  return -812.30  ETA 0:42``."""
    share = min(1.0, p.env_steps / p.budget) if p.budget > 0 else 0.0
    filled = round(share * BAR)
    ret = console.shown_return(p.return_mean)
    return (
        f"  {p.node_id:<10} [{'#' * filled}{'-' * (BAR - filled)}] "
        f"{p.env_steps:>9,} / {p.budget:<9,} env steps  return {ret}  ETA {_clock(p.eta_s())}"
    )


def render(
    training: list[NodeProgress],
    *,
    starting: list[str],
    pending: list[str],
    judging: list[str],
    judged: list[str],
) -> list[str]:
    """The view's lines: the training nodes' bars, then the other nodes by phase (starting:
    handed to a trial that has not reported yet)."""
    lines = [f"training ({len(training)})"] + [bar_line(p) for p in training]
    phases = (("starting", starting), ("pending", pending), ("judging", judging))
    for phase, ids in (*phases, ("judged", judged)):
        if ids:
            lines.append(f"{phase} ({len(ids)}): {', '.join(ids)}")
    return lines


class LiveView(Callback):
    """Follows the tree's trials and redraws the view (Tune callback)."""

    def __init__(self, tree: Algorithm1) -> None:
        self.tree = tree
        self.training: dict[str, NodeProgress] = {}
        self.drawn_at = 0.0

    @staticmethod
    def wanted() -> bool:
        """On a terminal, at the default verbosity or more."""
        return sys.stderr.isatty() and console.LOGGER.isEnabledFor(logging.INFO)

    def lines(self) -> list[str]:
        nodes = self.tree.state.nodes.values()
        pending = [n.node_id for n in nodes if n.status == NodeStatus.PENDING]
        judged = [f"{n.node_id} ({n.split_verdict})" for n in nodes if n.split_verdict is not None]
        busy = self.tree.live | set(self.training)
        return render(
            sorted(self.training.values(), key=lambda p: p.node_id),
            starting=sorted(self.tree.live - set(self.training)),
            pending=[i for i in sorted(pending) if i not in busy],
            judging=sorted(self.tree.judging),
            judged=sorted(judged),
        )

    def on_trial_result(
        self, iteration: int, trials: list, trial: Any, result: dict, **info: Any
    ) -> None:
        node_id = result.get("node_id")
        if node_id is None:
            return
        now, steps = time.time(), int(result.get("env_steps", 0))
        earlier = self.training.get(node_id)
        self.training[node_id] = NodeProgress(
            node_id=node_id,
            env_steps=steps,
            budget=int(result.get("budget_env_steps", 0)),
            return_mean=float(result.get("return_mean", math.nan)),
            first_steps=earlier.first_steps if earlier else steps,
            first_at=earlier.first_at if earlier else now,
            at=now,
        )
        if now - self.drawn_at >= REDRAW_S:
            self.drawn_at = now
            console.refresh()

    def on_trial_complete(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
        self._ended(trial)

    def on_trial_error(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
        self._ended(trial)

    def _ended(self, trial: Any) -> None:
        self.training.pop(str(trial.config.get("node_id")), None)
        console.refresh()
