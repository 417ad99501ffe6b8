"""A cell's baselines as the side work of its tree's experiment (:mod:`ctxtree.tree.side_work`):
each baseline policy is a trial of the tree's Tune experiment, started when a CPU would
otherwise idle (while the root trains alone, while a split is judged) and as soon as what it
starts from exists: pi_base and the F0 cluster baselines at once, the F1 cluster baselines
once the tree's root is trained (they start from it, :func:`starts_from_tree`), base_fair
once the tree is finished (its budget is the tree's total). Outcomes are recorded in the
baselines' own run directory as :func:`~ctxtree.experiments.baselines.train_baselines` does;
a trial reads its plan from that store and the tree's (:class:`BaselinePlans`).
"""

from __future__ import annotations

from dataclasses import dataclass

from ctxtree.config import JobConfig
from ctxtree.envs.contexts import ContextSet
from ctxtree.experiments.baselines import (
    TreeStart,
    baseline_nodes,
    baseline_plan,
    method_of_node,
    starts_from_tree,
    tree_start,
)
from ctxtree.tree.algorithm1 import Algorithm1, TrialOutcome
from ctxtree.tree.driver import ROOT_ID
from ctxtree.tree.node import NodeRecord, NodeStatus
from ctxtree.tree.progress import log
from ctxtree.tree.store import TreeState, TreeStore
from ctxtree.tree.trial import TrialPlan
from ctxtree.tree.tuners import record_ended_trial


@dataclass(frozen=True)
class BaselinePlans:
    """A baseline trial's plan, read in its process from the baselines' store (its node, the
    base_fair budget set when it was offered) and the tree's (the root it may start from).

    None for a node the store no longer holds as pending (a trial Tune resumed after a kill
    although the driver had already recorded it), as for the tree's nodes.
    """

    job: JobConfig
    run_dir: str
    tree_dir: str

    def plan(self, node_id: str) -> TrialPlan | None:
        node = TreeStore(self.run_dir).read_nodes().nodes.get(node_id)
        if node is None or node.status != NodeStatus.PENDING:
            return None
        return _plan(self.job, node, tree_dir=self.tree_dir)


def _plan(job: JobConfig, node: NodeRecord, *, tree_dir: str) -> TrialPlan:
    start = _start(job, node, tree_dir=tree_dir)
    return baseline_plan(job, node, fair_steps=node.target_steps or 0, start=start)


def _start(job: JobConfig, node: NodeRecord, *, tree_dir: str) -> TreeStart | None:
    """Where the baseline starts from: the tree's root, or None (scratch)."""
    return tree_start(job, tree_dir) if starts_from_tree(job, node.node_id) else None


class BaselineTrials:
    """One cell's baseline policies, trained beside its tree (see the module doc)."""

    def __init__(
        self,
        *,
        job: JobConfig,
        contexts: ContextSet,
        run_dir: str,
        methods: list[str],
        tree_dir: str,
    ) -> None:
        self.job, self.tree_dir = job, tree_dir
        self.store = TreeStore(run_dir)
        nodes = baseline_nodes(job=job, contexts=contexts, methods=methods)
        first = TreeState(nodes={n.node_id: n for n in nodes})
        self.state = self.store.start_or_resume(job, contexts, first).state
        self.live: set[str] = set()
        self._storage_error: Exception | None = None

    @property
    def plans(self) -> BaselinePlans:
        return BaselinePlans(self.job, self.store.run.location, self.tree_dir)

    @property
    def run_dir(self) -> str:
        return self.store.uri

    @property
    def storage_error(self) -> Exception | None:
        return self._storage_error

    @property
    def trial_ids(self) -> frozenset[str]:
        return frozenset(self.state.nodes)

    def next(self, tree: Algorithm1) -> str | None:
        """The first pending baseline (base_fair, base, direct, oracle; F0 before F1) whose
        start exists; its budget or start is stored before it is offered."""
        for node in self.state.pending():
            if node.node_id not in self.live and self._ready(node, tree):
                self._prepare(node, tree)
                self.live.add(node.node_id)
                log(f"node {node.node_id}: training ({node.n_contexts} contexts)")
                return node.node_id
        return None

    def _ready(self, node: NodeRecord, tree: Algorithm1) -> bool:
        if method_of_node(node.node_id).family == "base_fair":
            return tree.finished()
        if starts_from_tree(self.job, node.node_id):
            root = tree.state.nodes.get(ROOT_ID)
            return root is not None and root.status == NodeStatus.DONE
        return True

    def _prepare(self, node: NodeRecord, tree: Algorithm1) -> None:
        """Store what the trial reads: base_fair's budget (the tree's total env steps, root
        included) and, for a baseline that starts from the root, the root's env steps."""
        if method_of_node(node.node_id).family == "base_fair":
            node.target_steps = sum(n.env_steps for n in tree.state.nodes.values())
        start = _start(self.job, node, tree_dir=self.tree_dir)
        if start is not None and start.init == "continue":
            node.start_steps = start.env_steps  # its budget is on top of the root's
        self._store()

    def running(self, node_ids: set[str]) -> None:
        self.live = set(node_ids)

    def trained(self, outcome: TrialOutcome) -> None:
        """Record an ended baseline trial (if still pending) and store the baselines."""
        node = self.state.nodes[outcome.node_id]
        self.live.discard(outcome.node_id)
        if node.status != NodeStatus.PENDING:
            return  # a resumed trial of a node recorded before the kill (it trained nothing)
        self._storage_error = record_ended_trial(
            node,
            self.state,
            checkpoint=outcome.checkpoint,
            metrics=outcome.metrics,
            error=outcome.error,
        )
        self._store()

    def busy(self) -> bool:
        return bool(self.live)

    def finished(self) -> bool:
        return not self.live and not self.state.pending()

    def _store(self) -> None:
        """Write the baselines (after every change); a full or unreachable storage stops
        new trials (the last write stays)."""
        if self._storage_error is None:
            self._storage_error = self.store.write_tree_or_fault(self.state, what="the baselines")
