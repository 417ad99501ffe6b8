"""Algorithm 1 on Ray Tune: train -> judge -> embed -> cluster -> decide -> fan out -> store
-> recurse, node by node.

The driver keeps the cluster tree; the whole tree is one Tune experiment whose trials are
its nodes (one CPU each, as many at once as the cluster allows; Tune runs are never nested
in trials). Tune asks the driver for trials (:class:`~ctxtree.tree.tune_hooks.NodeSearcher`)
and tells it when one ends; the driver then records the node, judges the split that made it
once its siblings are trained too (``tree.prune``, :mod:`ctxtree.tree.prune`), embeds the
node's contexts with its critic's context tower, applies the split rule, adds the children
as pending nodes and stores the tree, so a node's children start as soon as it is expanded,
whatever the rest of its level is doing (:mod:`ctxtree.tree.schedule` says what is ready).
A rerun on the same run directory continues where it stopped: finished nodes are kept and
Tune's experiment is restored (interrupted trials resume from their checkpoints).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import ray
from ray import tune
from ray.tune.experiment import Trial

from ctxtree.config import JobConfig
from ctxtree.config.checks import check_tree
from ctxtree.envs.contexts import ContextSet, sample_contexts
from ctxtree.envs.effects import check_effects
from ctxtree.interrupts import tune_running
from ctxtree.ray_session import start_ray
from ctxtree.run_dir import StorageFull, storage_full
from ctxtree.training.algorithm import check_algorithm_config
from ctxtree.training.policy import load_f1
from ctxtree.tree.clustering import Partition
from ctxtree.tree.node import NodeRecord, NodeRole, NodeStatus, continuation_id
from ctxtree.tree.progress import log
from ctxtree.tree.prune import Judgement, finish_judgement, start_judgement
from ctxtree.tree.schedule import next_work, tree_finished
from ctxtree.tree.split_rule import SplitDecision, decide_split
from ctxtree.tree.store import NodeEmbeddings, TreeState, TreeStore
from ctxtree.tree.trial import StoredPlans, node_budget, trial_trainable
from ctxtree.tree.tune_hooks import FINISHED, GrowthCallback, NodeSearcher, growing
from ctxtree.tree.tuners import record_trial, restorable, run_config

ROOT_ID = "0"
EXPERIMENT = "tree"
"""The tree's Tune experiment, under ``<run_dir>/tune``."""


@dataclass(frozen=True)
class RunOutcome:
    """How a run ended."""

    run_dir: str
    nodes: int
    leaves: int
    failed: list[str]
    env_steps: int

    @property
    def ok(self) -> bool:
        return not self.failed


# ------------------------------------------------------------------------------ the story


def run_job(job: JobConfig, run_dir: str, *, address: str | None = None) -> RunOutcome:
    """Run Algorithm 1 for ``job`` into ``run_dir`` (resuming a run of the same job there).

    Raises:
        ConfigError: before anything starts, for tree settings the job cannot meet or a run
            directory that holds another job.
    """
    check_tree(job)
    contexts = sample_contexts(job.contexts)
    check_effects(job, contexts)
    check_algorithm_config(job, contexts)
    store = TreeStore(run_dir)
    state, resumed = store.start_or_resume(job, contexts, _new_tree(job, contexts))
    log(
        f"{'resuming' if resumed else 'starting'} {job.name} in {store.uri}: "
        f"{len(state.nodes)} nodes stored; TensorBoard: tensorboard --logdir "
        f"{store.run.tune_storage()}"
    )
    start_ray(address)
    grower = TreeGrower(job=job, store=store, contexts=contexts, state=state)
    grower.advance()  # what a killed run left undone: judgements, expansions
    if not tree_finished(state, prune=job.tree.prune):
        try:
            with growing(grower), _pending_trials(), tune_running():
                _tree_tuner(job, store, contexts).fit()  # train, and grow as trials end
        except Exception:
            if grower.storage_error is None:
                raise  # else Tune failed on the full storage too: StorageFull below
    if grower.storage_error is not None:
        raise StorageFull(f"{store.uri}: {grower.storage_error}")
    if not tree_finished(state, prune=job.tree.prune):
        pending = ", ".join(n.node_id for n in state.pending()) or "none"
        raise RuntimeError(f"the tree's Tune experiment ended early (pending: {pending})")
    return _outcome(store, state)


class TreeGrower:
    """The driver's side of the tree's experiment: records each ended trial, judges, embeds,
    clusters, decides and fans out as soon as the tree allows, and stores after each change.
    """

    def __init__(
        self, *, job: JobConfig, store: TreeStore, contexts: ContextSet, state: TreeState
    ) -> None:
        self.job, self.store, self.contexts, self.state = job, store, contexts, state
        self.live: set[str] = set()
        """Nodes with a trial that has not ended (Tune's trials, or one just proposed)."""
        self.judging: dict[str, Judgement] = {}
        self.storage_error: str | None = None
        """Set when the run's storage filled up: no new trials; the run stops, resumable."""

    def next_node(self) -> str | None:
        """A pending node for Tune to train (largest first), None for now, or FINISHED.

        The tree is advanced first: while no trial is live, Tune only calls this (about once
        a second), not its step callbacks, so judgements are collected here too.
        """
        self.advance()
        if self.storage_error is not None:
            return None if self.live else FINISHED
        work = next_work(self.state, prune=self.job.tree.prune, busy=self._busy())
        if work.train:
            node = work.train[0]
            self.live.add(node.node_id)
            log(f"node {node.node_id}: training ({node.n_contexts} contexts)")
            return node.node_id
        if self.live or self.judging or work.judge or work.expand:
            return None
        return FINISHED

    def on_step(self, trials: list[Trial]) -> None:
        """Follow Tune's live trials; collect finished judgements and grow the tree."""
        self.live = {
            str(t.config["node_id"])
            for t in trials
            if "node_id" in t.config and t.status not in (Trial.TERMINATED, Trial.ERROR)
        }
        self.advance()

    def on_trial_end(self, trial: Trial, *, failed: bool) -> None:
        """Record the node of an ended trial (if still pending), then grow the tree."""
        node_id = str(trial.config.get("node_id"))
        node = self.state.nodes.get(node_id)
        self.live.discard(node_id)
        if node is None or node.status != NodeStatus.PENDING:
            return  # a resumed trial of a node recorded before the kill (it trained nothing)
        error = _trial_error(trial) if failed else None
        if storage_full(error):  # not the node's fault: it stays pending for the rerun
            self.storage_error = f"node {node_id}'s trial could not write: storage full"
            return
        record_trial(
            node, self.state, checkpoint=trial.checkpoint, metrics=trial.last_result, error=error
        )
        self.advance(changed=True)

    def advance(self, *, changed: bool = False) -> None:
        """Every step the tree allows now, short of training: finish and start judgements,
        expand trained nodes; store the tree when anything changed."""
        for parent_id, judgement in list(self.judging.items()):
            if judgement.ready():
                del self.judging[parent_id]
                verdict = finish_judgement(self.job, self.state, judgement)  # did it pay?
                log(f"node {parent_id}: {verdict.summary()}")
                changed = True
        work = next_work(self.state, prune=self.job.tree.prune, busy=self._busy())
        for parent in work.judge:
            self.judging[parent.node_id] = start_judgement(
                self.job, self.contexts, parent, self.state
            )
        for node in work.expand:
            expand(self.job, self.contexts, node, self.state)  # embed, cluster, decide, fan out
            changed = True
        if changed and self.storage_error is None:
            try:
                self.store.write_tree(self.state)  # store after every change
            except OSError as err:
                if not storage_full(err):
                    raise
                self.storage_error = f"writing the tree: {err}"  # the last write stays

    def _busy(self) -> set[str]:
        return self.live | set(self.judging)


def _new_tree(job: JobConfig, contexts: ContextSet) -> TreeState:
    root = NodeRecord(
        node_id=ROOT_ID,
        parent_id=None,
        depth=0,
        algorithm=job.training.algorithm,
        n_contexts=len(contexts),
        members=[int(c) for c in contexts.ids],
    )
    return TreeState(nodes={ROOT_ID: root})


def expand(job: JobConfig, contexts: ContextSet, node: NodeRecord, state: TreeState) -> None:
    """Embed a trained node's contexts with its critic, decide, and add its children."""
    members = contexts.subset(node.members)
    emb = load_f1(node.checkpoint).context_embeddings(
        members.observed, metric=job.clustering.metric
    )
    decision = decide_split(
        embeddings=emb,
        node_silhouette=node.node_silhouette,
        depth=node.depth,
        tree=job.tree,
        clustering=job.clustering,
    )
    _record_decision(node, decision)
    part = decision.partition if decision.split else None
    state.embeddings[node.node_id] = NodeEmbeddings(
        members.ids, emb, None if part is None else part.labels
    )
    log(f"node {node.node_id}: {'split' if part else 'leaf'} - {decision.reason}")
    if part is not None:
        kids = _children(job, node, members.ids, part)
        for child in kids:
            state.nodes[child.node_id] = child
        if job.tree.prune and job.tree.judge_against == "continued":
            continuation = _continuation(job, node, kids)
            state.nodes[continuation.node_id] = continuation


def _children(
    job: JobConfig, node: NodeRecord, member_ids: np.ndarray, part: Partition
) -> list[NodeRecord]:
    """The pending children of a node that splits by ``part`` (to be judged after the share
    ``tree.judge_at`` of their budget)."""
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
    if job.tree.prune and job.tree.judge_at < 1:
        for kid in kids:
            kid.target_steps = max(1, round(job.tree.judge_at * node_budget(job, kid.n_contexts)))
    return kids


def _continuation(job: JobConfig, node: NodeRecord, kids: list[NodeRecord]) -> NodeRecord:
    """The compute-matched alternative of a split: ``node``'s algorithm restored and trained
    on, on all its contexts, for the env steps its children train before their judgement."""
    return NodeRecord(
        node_id=continuation_id(node.node_id),
        parent_id=node.node_id,
        depth=node.depth + 1,
        algorithm=node.algorithm,
        n_contexts=node.n_contexts,
        members=list(node.members),
        role=NodeRole.CONTINUATION,
        split=False,
        start_steps=node.start_steps + node.env_steps,
        target_steps=sum(k.target_steps or node_budget(job, k.n_contexts) for k in kids),
    )


# ------------------------------------------------------------------------------ details


def _tree_tuner(job: JobConfig, store: TreeStore, contexts: ContextSet) -> tune.Tuner:
    """The tree's Tuner: its trials are proposed by the driver; restored after a kill."""
    experiment = f"{store.run.tune_storage()}/{EXPERIMENT}"
    trainable = trial_trainable(
        job=job, contexts=contexts, plans=StoredPlans(job=job, run_dir=store.run.location)
    )
    if restorable(experiment):
        log(f"restoring the tree's trials from {experiment}")
        # errored trials stay errored: their nodes are stored as failed
        return tune.Tuner.restore(
            experiment, trainable=trainable, resume_unfinished=True, resume_errored=False
        )
    return tune.Tuner(
        trainable,
        # reuse_actors: a node's trial runs in the process of an ended one (no process start
        # per node: bench/tree_wall.py measured 1.36x -> 1.06x the lower bound)
        tune_config=tune.TuneConfig(search_alg=NodeSearcher(), num_samples=-1, reuse_actors=True),
        run_config=run_config(job, store, name=EXPERIMENT, callbacks=(GrowthCallback(),)),
    )


@contextlib.contextmanager
def _pending_trials() -> Iterator[None]:
    """Let Tune start as many trials at once as the cluster has CPUs while the tree grows.

    For a custom searcher Tune keeps one pending trial (``TUNE_MAX_PENDING_TRIALS_PG``), so
    the processes of nodes proposed together would start one after another; a value the
    user set is kept.
    """
    key = "TUNE_MAX_PENDING_TRIALS_PG"
    if key in os.environ:
        yield
        return
    os.environ[key] = str(max(1, int(ray.cluster_resources().get("CPU", 1))))
    try:
        yield
    finally:
        os.environ.pop(key, None)


def _trial_error(trial: Trial) -> str:
    """A failed trial's error: Tune's error file, on the driver (it reaches the run's storage
    only at Tune's next sync) or else in storage; its own failure to read (a file truncated
    by a full disk) is the error then."""
    local = trial.error_file
    try:
        if local is not None and os.path.exists(local):
            with open(local) as src:
                return src.read()
        return str(trial.get_error() or f"trial {trial.trial_id} failed (no error file)")
    except Exception as err:
        return f"trial {trial.trial_id} failed; its error could not be read ({err!r})"


def _record_decision(node: NodeRecord, decision: SplitDecision) -> None:
    node.split = decision.split
    node.split_reason = decision.reason
    node.rule_value = decision.rule_value
    if decision.partition is not None:
        node.k = decision.partition.k
        node.k_silhouette = decision.partition.silhouette


def _outcome(store: TreeStore, state: TreeState) -> RunOutcome:
    failed = [n.node_id for n in state.nodes.values() if n.status == NodeStatus.FAILED]
    outcome = RunOutcome(
        run_dir=store.uri,
        nodes=len(state.nodes),
        leaves=len(state.leaves()),
        failed=failed,
        env_steps=sum(n.env_steps for n in state.nodes.values()),
    )
    log(
        f"finished: {outcome.nodes} nodes, {outcome.leaves} leaves, {outcome.env_steps} env "
        f"steps{', failed: ' + ', '.join(failed) if failed else ''}"
    )
    return outcome
