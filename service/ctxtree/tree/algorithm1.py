"""Algorithm 1 as a loop over an executor: train the ready nodes; for each trained one embed its
contexts, cluster them (K by silhouette), decide, judge the split that made it, expand; until
nothing is pending.

:func:`grow` is the loop. Its body for the tree as it stands is :meth:`Algorithm1.step`: judge
the splits whose children are trained (``tree.prune``, beyond the paper), then for each
trained node embed its contexts with its critic's context tower, cluster the embeddings,
apply the split rule and fan out the children as pending nodes, and store the tree. An
executor (:class:`NodeExecutor`) trains what :meth:`Algorithm1.next` offers, as many nodes at
once as it can, and hands each ended training back (:meth:`Algorithm1.trained`), which steps
the tree again, so a node's children start as soon as it is expanded, whatever the rest of
its level is doing (:mod:`ctxtree.tree.schedule` says what is ready). Executors: Tune's
experiment (:class:`ctxtree.tree.tune_executor.TuneExecutor`, every cluster's trials in
parallel) and one process (:class:`ctxtree.tree.local_executor.InProcessExecutor`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from ray.train import Checkpoint

from ctxtree.config import JobConfig
from ctxtree.envs.contexts import ContextSet
from ctxtree.training.policy import load_f1
from ctxtree.tree.clustering import Partition, partition
from ctxtree.tree.node import NodeRecord, NodeRole, NodeStatus, continuation_id
from ctxtree.tree.progress import log
from ctxtree.tree.prune import Judgement, finish_judgement, judging_steps, start_judgement
from ctxtree.tree.schedule import TreeWork, next_work, tree_finished
from ctxtree.tree.split_rule import SplitDecision, decide_split
from ctxtree.tree.store import NodeEmbeddings, TreeState, TreeStore
from ctxtree.tree.trial import PlanSource, node_budget
from ctxtree.tree.tuners import record_ended_trial


@dataclass(frozen=True)
class TrialOutcome:
    """How one node's training ended, as an executor hands it back."""

    node_id: str
    checkpoint: Checkpoint | None
    metrics: dict[str, Any]
    """The trial's last report (``final`` set when it trained to the end)."""
    error: str | None = None


@dataclass(frozen=True)
class Next:
    """What the tree offers an executor now."""

    node_id: str | None
    """A pending node to train now (largest first); None: none for now."""
    finished: bool = False
    """Nothing is left to train, judge or expand, and nothing is training."""


class SideWork(Protocol):
    """Trials an executor runs beside a tree on the CPUs it leaves idle (a comparison cell's
    baselines; :mod:`ctxtree.tree.side_work`), offered after the tree's own nodes."""

    @property
    def plans(self) -> PlanSource:
        """Where a side trial finds its plan (read in the trial's process)."""
        ...

    @property
    def run_dir(self) -> str:
        """Where the side work stores its trials' outcomes (its run directory)."""
        ...

    @property
    def storage_error(self) -> Exception | None:
        """Set when recording a trial hit a full or unreachable storage: nothing more is
        offered, the run stops resumable."""
        ...

    @property
    def trial_ids(self) -> frozenset[str]:
        """The node ids of these trials (never a tree node's)."""
        ...

    def next(self, tree: Algorithm1) -> str | None:
        """A trial ready to start now beside ``tree`` (None: none for now)."""
        ...

    def running(self, node_ids: set[str]) -> None:
        """Those of these trials that the executor is training now."""
        ...

    def trained(self, outcome: TrialOutcome) -> None:
        """Record one ended trial."""
        ...

    def busy(self) -> bool:
        """Some trial is offered or training."""
        ...

    def finished(self) -> bool:
        """Nothing left to offer, nothing training."""
        ...


class NodeExecutor(Protocol):
    """Trains the tree's nodes: Tune's experiment, or one process."""

    def run(self, tree: Algorithm1, side: SideWork | None = None) -> None:
        """Train the nodes ``tree.next()`` offers and hand each ended training to
        ``tree.trained()``, until ``tree.next()`` says the tree is finished; with ``side``,
        its trials too, on the CPUs the tree leaves idle (:mod:`ctxtree.tree.side_work`)."""
        ...


def grow(tree: Algorithm1, executor: NodeExecutor, *, side: SideWork | None = None) -> None:
    """Algorithm 1 until nothing is pending: finish what a killed run left (judgements,
    expansions), then train the ready nodes, each ended one stepping the tree (and the side
    work's trials beside them, until they are done too)."""
    tree.step()
    if not tree.finished() or (side is not None and not side.finished()):
        executor.run(tree, side)


class Algorithm1:
    """One growing tree: its nodes, stored after every change, and the steps of Algorithm 1."""

    def __init__(
        self, *, job: JobConfig, store: TreeStore, contexts: ContextSet, state: TreeState
    ) -> None:
        self.job, self.store, self.contexts, self.state = job, store, contexts, state
        self.live: set[str] = set()
        """Nodes whose training has not ended (offered to the executor, or running)."""
        self.judging: dict[str, Judgement] = {}
        self.storage_error: Exception | None = None
        """Set when the run's storage filled up or cannot be reached (StorageFull,
        StorageUnavailable): no new trainings; the run stops, resumable."""

    # ---------------------------------------------------------------- the loop's body

    def step(self, *, changed: bool = False) -> None:
        """Everything the tree allows now, short of training: judge, then embed, cluster,
        decide and fan out each trained node; store the tree when anything changed."""
        changed = self.judge() or changed
        for node in self._work().expand:
            embeddings = self.embed(node)  # phi_c(c_i) of the node's contexts
            clusters = self.cluster(node, embeddings)  # K-means (or DBSCAN), K by silhouette
            decision = self.decide(node, clusters)  # the split rule
            self.fan_out(node, embeddings, decision)  # the children, pending
            changed = True
        if changed:
            self._store()

    def judge(self) -> bool:
        """Collect finished judgements (did a split pay?) and start those now ready."""
        changed = False
        for parent_id, judgement in list(self.judging.items()):
            if judgement.ready():
                del self.judging[parent_id]
                outcome = finish_judgement(self.job, self.state, judgement)
                log(f"node {parent_id}: {outcome}")
                changed = True
        for parent in self._work().judge:
            self.judging[parent.node_id] = start_judgement(
                self.job, self.contexts, parent, self.state
            )
        return changed

    def embed(self, node: NodeRecord) -> np.ndarray:
        """phi_c of the node's contexts, from its own critic's context tower."""
        members = self.contexts.subset(node.members)
        return load_f1(node.trained_checkpoint()).context_embeddings(
            members.observed, metric=self.job.clustering.metric
        )

    def cluster(self, node: NodeRecord, embeddings: np.ndarray) -> Partition | None:
        """The best partition of the embeddings (None: none admissible, or max depth)."""
        if node.depth >= self.job.tree.max_depth:
            return None
        return partition(embeddings, self.job.clustering, min_size=self.job.tree.min_cluster_size)

    def decide(self, node: NodeRecord, clusters: Partition | None) -> SplitDecision:
        """Apply the split rule and record its decision in the node."""
        decision = decide_split(
            partition=clusters,
            node_silhouette=node.node_silhouette,
            depth=node.depth,
            tree=self.job.tree,
        )
        node.split, node.split_reason = decision.split, decision.reason
        node.rule_value = decision.rule_value
        if decision.partition is not None:
            node.k, node.k_silhouette = decision.partition.k, decision.partition.silhouette
        log(f"node {node.node_id}: {'split' if decision.split else 'leaf'} - {decision.reason}")
        return decision

    def fan_out(self, node: NodeRecord, embeddings: np.ndarray, decision: SplitDecision) -> None:
        """Store the node's embeddings and add its children (and its continuation, the
        alternative they are judged against) as pending nodes."""
        part = decision.partition if decision.split else None
        member_ids = self.contexts.subset(node.members).ids
        self.state.embeddings[node.node_id] = NodeEmbeddings(
            member_ids, embeddings, None if part is None else part.labels
        )
        if part is None:
            return
        kids = children(self.job, node, member_ids, part)
        for child in kids:
            self.state.nodes[child.node_id] = child
        if self.job.tree.trains_continuations:
            for index in range(1, self.job.tree.continuations + 1):
                alternative = continuation(self.job, node, kids, index=index)
                self.state.nodes[alternative.node_id] = alternative

    # ---------------------------------------------------------------- the executor's side

    def next(self) -> Next:
        """A pending node to train now, none for now, or finished (after stepping the tree:
        while nothing trains, an executor's polling is what moves judgements on)."""
        self.step()
        if self.storage_error is not None:
            return Next(None, finished=not self.live)
        work = self._work()
        if work.train:
            node = work.train[0]
            self.live.add(node.node_id)
            log(f"node {node.node_id}: training ({node.n_contexts} contexts)")
            return Next(node.node_id)
        busy = self.live or self.judging or work.judge or work.expand
        return Next(None, finished=not busy)

    def running(self, node_ids: set[str]) -> None:
        """The nodes the executor is training now; then step the tree."""
        self.live = set(node_ids)
        self.step()

    def trained(self, outcome: TrialOutcome) -> None:
        """Record an ended training in its node (if still pending), then step the tree."""
        node = self.state.nodes.get(outcome.node_id)
        self.live.discard(outcome.node_id)
        if node is None or node.status != NodeStatus.PENDING:
            return  # a resumed trial of a node recorded before the kill (it trained nothing)
        self.storage_error = record_ended_trial(
            node,
            self.state,
            checkpoint=outcome.checkpoint,
            metrics=outcome.metrics,
            error=outcome.error,
        )
        if self.storage_error is None:
            self.step(changed=True)

    def finished(self) -> bool:
        """Nothing left to train, judge or expand."""
        return tree_finished(self.state, prune=self.job.tree.prune)

    # ---------------------------------------------------------------- details

    def _work(self) -> TreeWork:
        return next_work(self.state, prune=self.job.tree.prune, busy=self.live | set(self.judging))

    def _store(self) -> None:
        """Write the tree (after every change); a full or unreachable storage stops new
        trainings (the last write stays)."""
        if self.storage_error is None:
            self.storage_error = self.store.write_tree_or_fault(self.state, what="the tree")


def children(
    job: JobConfig, node: NodeRecord, member_ids: np.ndarray, part: Partition
) -> list[NodeRecord]:
    """The pending children of a node that splits by ``part`` (to be judged, or probed,
    after the share ``tree.judge_at``, or ``tree.probe_at``, of their budget)."""
    kids = [
        NodeRecord(
            node_id=f"{node.node_id}.{j}",
            parent_id=node.node_id,
            depth=node.depth + 1,
            algorithm=node.algorithm,
            n_contexts=int(np.sum(part.labels == j)),
            members=[int(c) for c in member_ids[part.labels == j]],
            node_silhouette=part.child_silhouette(j),
            centroid=part.centroids[j].astype(np.float32).tolist(),
        )
        for j in range(part.k)
    ]
    if job.tree.init == "continue":  # a child restores its parent's algorithm
        for kid in kids:
            kid.start_steps = node.start_steps + node.env_steps
    if job.tree.prune and job.tree.first_judgement < 1:
        share = job.tree.first_judgement
        for kid in kids:
            kid.target_steps = max(1, round(share * node_budget(job, kid.n_contexts)))
    return kids


CONTINUATION_SEED_STRIDE = 100_000
"""Continuation ``i`` of a split trains with ``training.seed + (i - 1) * stride``."""


def continuation(
    job: JobConfig, node: NodeRecord, kids: list[NodeRecord], *, index: int = 1
) -> NodeRecord:
    """The compute-matched alternative of a split: ``node``'s algorithm restored and trained
    on, on all its contexts, for the env steps its children train before their judgement
    (the ``index``-th of ``tree.continuations``, with its own training seed after the first)."""
    return NodeRecord(
        node_id=continuation_id(node.node_id, index),
        parent_id=node.node_id,
        depth=node.depth + 1,
        algorithm=node.algorithm,
        n_contexts=node.n_contexts,
        members=list(node.members),
        role=NodeRole.CONTINUATION,
        split=False,
        start_steps=node.start_steps + node.env_steps,
        target_steps=judging_steps(job, kids),
        seed=None if index == 1 else job.training.seed + (index - 1) * CONTINUATION_SEED_STRIDE,
    )
