"""Algorithm 1 on Ray Tune: train -> judge -> embed -> cluster -> decide -> fan out -> store
-> recurse.

The driver keeps the cluster tree. Each level of the tree is one Tune ``Tuner`` whose trials
are that level's nodes (one CPU each, so they run in parallel as the cluster allows); Tune
runs are never nested in trials. After a level, splits that did not pay are undone
(``tree.prune``, :mod:`ctxtree.tree.prune`); then the driver loads each trained node's F1
module from its checkpoint, embeds the node's contexts with its critic's context tower,
applies the split rule and adds the children as pending nodes of the next level. The tree is
stored after every level; a rerun on the same run directory continues where it stopped
(finished nodes are kept, an interrupted level's Tuner is restored).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from ray import tune
from ray.tune import Callback

from ctxtree.config import JobConfig
from ctxtree.config.checks import check_tree
from ctxtree.envs.contexts import ContextSet, sample_contexts
from ctxtree.ray_session import start_ray
from ctxtree.run_dir import location_of
from ctxtree.training.algorithm import check_algorithm_config
from ctxtree.training.policy import load_f1
from ctxtree.tree.clustering import Partition
from ctxtree.tree.prune import prune_level
from ctxtree.tree.split_rule import SplitDecision, decide_split
from ctxtree.tree.store import NodeEmbeddings, NodeRecord, NodeStatus, TreeState, TreeStore
from ctxtree.tree.tracking import tracker_callbacks
from ctxtree.tree.trial import TrialPlan, plan_trial, trial_trainable

ROOT_ID = "0"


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


def log(message: str) -> None:
    """Progress goes to stderr (results go to stdout)."""
    print(f"[ctxtree {time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)


class _Progress(Callback):
    """Prints each node's env steps and return as its trial reports."""

    def on_trial_result(
        self, iteration: int, trials: list, trial: Any, result: dict, **info: Any
    ) -> None:
        ret = result.get("return_mean", float("nan"))
        log(
            f"  node {result.get('node_id')}: {int(result.get('env_steps', 0))} env steps, "
            f"return {ret:.2f}"
        )

    def on_trial_error(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
        log(f"  trial {trial.trial_id} failed (Tune retries it if attempts are left)")


# ------------------------------------------------------------------------------ the story


def run_job(job: JobConfig, run_dir: str, *, address: str | None = None) -> RunOutcome:
    """Run Algorithm 1 for ``job`` into ``run_dir`` (resuming a run of the same job there).

    Raises:
        ConfigError: before anything starts, for tree settings the job cannot meet or a run
            directory that holds another job.
    """
    check_tree(job)
    contexts = sample_contexts(job.contexts)
    check_algorithm_config(job, contexts)
    store = TreeStore(run_dir)
    state, resumed = store.start_or_resume(job, contexts, _new_tree(job, contexts))
    log(
        f"{'resuming' if resumed else 'starting'} {job.name} in {store.uri}: "
        f"{len(state.nodes)} nodes stored; TensorBoard: tensorboard --logdir "
        f"{store.run.tune_storage()}"
    )
    start_ray(address)
    while pending := state.pending():
        depth = min(n.depth for n in pending)
        level = [n for n in pending if n.depth == depth]
        train_level(job, store, contexts, level, state)  # train (one Tuner, in parallel)
        for parent in prune_level(job, contexts, level, state):  # did the split pay?
            log(f"node {parent}: {state.nodes[parent].split_reason}")
        for node in level:
            if node.status == NodeStatus.DONE:
                expand(job, contexts, node, state)  # embed, cluster, decide, fan out
        store.write_tree(state)  # store after every level
    return _outcome(store, state)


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


def train_level(
    job: JobConfig,
    store: TreeStore,
    contexts: ContextSet,
    level: list[NodeRecord],
    state: TreeState,
    *,
    plans: list[TrialPlan] | None = None,
) -> None:
    """Train every node of one level as trials of one Tuner; record what each spent.

    Args:
        plans: one per node of ``level``; None plans Algorithm 1's nodes (F1, the tree's
            budget rule, parent init as configured).
    """
    log(
        f"level {level[0].depth}: training {len(level)} node(s) "
        + ", ".join(f"{n.node_id} ({n.n_contexts} contexts)" for n in level)
    )
    plans = plans or [_trial_plan(job, n, state) for n in level]
    tuner = _tuner(job, store, contexts, level, plans)
    results = tuner.fit()
    by_node = {}
    for i in range(len(results)):
        result = results[i]
        by_node[(result.config or {})["node_id"]] = result
    for node in level:
        _record_trial(node, by_node.get(node.node_id), state)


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
        for child in _children(node, members.ids, part):
            state.nodes[child.node_id] = child


def _children(node: NodeRecord, member_ids: np.ndarray, part: Partition) -> list[NodeRecord]:
    """The pending children of a node that splits by ``part``."""
    return [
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


# ------------------------------------------------------------------------------ details


def _tuner(
    job: JobConfig,
    store: TreeStore,
    contexts: ContextSet,
    level: list[NodeRecord],
    plans: list[TrialPlan],
) -> tune.Tuner:
    """The level's Tuner; restored when an earlier run of this level was interrupted."""
    storage = store.run.tune_storage()
    name = f"level-{level[0].depth}"
    trainable = trial_trainable(job=job, contexts=contexts, plans=plans)
    experiment = f"{storage}/{name}"
    param_space = {"node_id": tune.grid_search([n.node_id for n in level])}
    if tune.Tuner.can_restore(experiment):
        log(f"restoring interrupted level {level[0].depth} from {experiment}")
        # The param space again: Tune's tuner.pkl (written when a Tuner is made) leaves it
        # out, so a level killed before its first trial was saved would restore as one
        # trial with an empty config.
        return tune.Tuner.restore(
            experiment,
            trainable=trainable,
            param_space=param_space,
            resume_unfinished=True,
            resume_errored=True,
        )
    return tune.Tuner(
        trainable,
        param_space=param_space,
        # reuse_actors stays off (Ray's default): with it, a trial restored after a SIGKILL
        # once started without its config (KeyError: 'node_id', 1 of 2 runs under load).
        run_config=tune.RunConfig(
            name=name,
            storage_path=storage,
            verbose=0,
            # the trials' group in a tracker: "<cell>/algo1", "<cell>/baselines" or the run
            callbacks=[_Progress(), *tracker_callbacks(job, group=_group(store))],
            failure_config=tune.FailureConfig(max_failures=job.tree.max_failures),
            checkpoint_config=tune.CheckpointConfig(num_to_keep=1),
        ),
    )


def _group(store: TreeStore) -> str:
    """The last two parts of a tree's run directory (``ppo-seed0/algo1``, ``runs/toy``)."""
    return "/".join(store.uri.rstrip("/").split("/")[-2:])


def _trial_plan(job: JobConfig, node: NodeRecord, state: TreeState) -> TrialPlan:
    """What the trial of an Algorithm 1 node trains on, and where it starts from."""
    parent = state.nodes.get(node.parent_id) if node.parent_id else None
    init = parent.checkpoint if (parent and job.tree.init == "parent") else None
    return plan_trial(job, node_id=node.node_id, members=node.members, parent_checkpoint=init)


def _record_trial(node: NodeRecord, result: Any, state: TreeState) -> None:
    """Copy a trial's outcome into its node (done with checkpoint, or failed with error)."""
    if result is None or result.error is not None or result.checkpoint is None:
        node.status = NodeStatus.FAILED
        node.error = repr(result.error) if result is not None else "trial did not run"
        log(f"node {node.node_id} failed: {node.error}")
        return
    m = result.metrics
    node.status = NodeStatus.DONE
    node.checkpoint = location_of(result.checkpoint.path, result.checkpoint.filesystem)
    node.env_steps = int(m.get("env_steps", 0))
    node.final_return = float(m.get("return_mean", float("nan")))
    node.trial_start, node.trial_end = float(m["trial_start"]), float(m["now"])
    node.wall_s = node.trial_end - node.trial_start
    node.ray_node_id = m.get("ray_node_id")
    df = result.metrics_dataframe
    # A resumed trial reports its whole curve again (Tune keeps the restored trial's
    # results), so the node's stored curve is replaced, not appended to.
    state.history = [h for h in state.history if h["node_id"] != node.node_id]
    if df is not None:
        state.history += [
            {
                "node_id": node.node_id,
                "iteration": int(r["iteration"]),
                "env_steps": int(r["env_steps"]),
                "return_mean": float(r["return_mean"]),
                "wall_s": float(r["wall_s"]),
            }
            for r in df.to_dict("records")
        ]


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
