"""Trials an executor runs beside a tree, on the CPUs the tree leaves idle: a comparison cell's
baselines, so that the cell is one barrier-free experiment (the root trains alone, a split is
judged between its probe and its full budget: a baseline fills each such gap).

The tree always goes first: :class:`WithSideWork` offers a side trial only when the tree has
no node ready, and hands each ended trial back to its owner. The side work says which of its
trials are ready (one may wait for the tree: a baseline that starts from the tree's root, or
that gets the tree's total budget), records their outcomes in its own store, and gives the
trial its plan (``SideWork.plans``) as the tree's store does for its nodes; the contract
itself, :class:`~ctxtree.tree.algorithm1.SideWork`, is the loop's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from ctxtree.tree.algorithm1 import Algorithm1, Next, SideWork, TrialOutcome
from ctxtree.tree.trial import PlanSource, TrialPlan


class TrialSource(Protocol):
    """What an executor trains: a tree (:class:`Algorithm1`), or one with side work."""

    def next(self) -> Next: ...

    def running(self, node_ids: set[str]) -> None: ...

    def trained(self, outcome: TrialOutcome) -> None: ...


class WithSideWork:
    """A tree and its side work as one source of trials: the tree's first."""

    def __init__(self, tree: Algorithm1, side: SideWork) -> None:
        self.tree, self.side = tree, side

    def next(self) -> Next:
        offer = self.tree.next()
        if offer.node_id is not None:
            return offer
        stopping = self.tree.storage_error is not None or self.side.storage_error is not None
        side_id = None if stopping else self.side.next(self.tree)
        if side_id is not None:
            return Next(side_id)
        settled = not self.side.busy() if stopping else self.side.finished()
        return Next(None, finished=offer.finished and settled)

    def running(self, node_ids: set[str]) -> None:
        ours = self.side.trial_ids
        self.side.running(node_ids & ours)
        self.tree.running(node_ids - ours)

    def trained(self, outcome: TrialOutcome) -> None:
        owner = self.side if outcome.node_id in self.side.trial_ids else self.tree
        owner.trained(outcome)


def trial_source(tree: Algorithm1, side: SideWork | None) -> TrialSource:
    """What an executor trains: the tree, with its side work if any."""
    return tree if side is None else WithSideWork(tree, side)


@dataclass(frozen=True)
class RoutedPlans:
    """The plans of one experiment's trials: the side work's for its trials, else the tree's."""

    tree: PlanSource
    side: PlanSource
    side_ids: frozenset[str]

    def plan(self, node_id: str) -> TrialPlan | None:
        return (self.side if node_id in self.side_ids else self.tree).plan(node_id)


def routed_plans(tree: PlanSource, side: SideWork | None) -> PlanSource:
    """The tree's plans, with the side work's for its trials if there is side work."""
    return tree if side is None else RoutedPlans(tree, side.plans, side.trial_ids)
