"""How the tree's one Tune experiment talks to the driver: a Searcher that proposes the
tree's pending nodes as trials, and a Callback that hands each step and each ended trial to
the driver's :class:`Grower`.

Tune pickles its searcher and callbacks into the experiment (``tuner.pkl``) and unpickles
them when the experiment is restored, so neither holds the tree: both find the grower the
driver registered for the experiment it is running (:func:`growing`; one tree grows at a
time in a driver).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from typing import Any, Protocol

from ray.tune import Callback
from ray.tune.search import Searcher

FINISHED = Searcher.FINISHED


class Grower(Protocol):
    """The driver's side of the tree's experiment."""

    def next_node(self) -> str | None:
        """A pending node to train now; None: none now; FINISHED: the tree is complete."""
        ...

    def on_step(self, trials: list[Any]) -> None:
        """Before Tune asks for trials: ``trials`` is every trial of the experiment."""
        ...

    def on_trial_end(self, trial: Any, *, failed: bool) -> None:
        """A trial finished (``failed``: it ran out of retries)."""
        ...


_CURRENT: list[Grower] = []


@contextlib.contextmanager
def growing(grower: Grower) -> Iterator[None]:
    """Register ``grower`` as the tree the driver's experiment grows while it runs."""
    if _CURRENT:
        raise RuntimeError("a tree is already growing in this process")
    _CURRENT.append(grower)
    try:
        yield
    finally:
        _CURRENT.clear()


def _grower() -> Grower:
    if not _CURRENT:
        raise RuntimeError("no tree is growing in this process (see tune_hooks.growing)")
    return _CURRENT[0]


class NodeSearcher(Searcher):
    """Proposes ``{"node_id": ..., "proposed_at": ...}`` for the tree's pending nodes, as the
    grower says (``proposed_at``: when, so that a trial can report how long it waited)."""

    def set_search_properties(self, metric: str | None, mode: str | None, config: dict, **spec):
        return True

    def suggest(self, trial_id: str) -> dict | None:
        node = _grower().next_node()
        if node == FINISHED:
            return FINISHED  # type: ignore[return-value]  # Tune's own sentinel, a str
        return None if node is None else {"node_id": node, "proposed_at": time.time()}

    def on_trial_complete(self, trial_id: str, result: dict | None = None, error: bool = False):
        """The Callback records trials (it sees their checkpoints); nothing to learn here."""

    def save_to_dir(self, checkpoint_dir: str, session_str: str = "default") -> None:
        """The tree's state is its store; this searcher has nothing of its own to save."""

    def restore_from_dir(self, checkpoint_dir: str) -> None:
        """See :meth:`save_to_dir`: a restored experiment reads the tree from the store."""


class GrowthCallback(Callback):
    """Hands Tune's steps and ended trials to the grower of its run."""

    def on_step_begin(self, iteration: int, trials: list, **info: Any) -> None:
        _grower().on_step(trials)

    def on_trial_complete(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
        _grower().on_trial_end(trial, failed=False)

    def on_trial_error(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
        _grower().on_trial_end(trial, failed=True)
