"""Algorithm 1 for one job: check, open the run's store, grow the tree, say how it ended.

The loop itself is :func:`ctxtree.tree.algorithm1.grow` (train -> embed -> cluster -> decide
-> judge -> fan out -> store -> recurse); by default Tune's experiment trains the nodes
(:class:`~ctxtree.tree.tune_executor.TuneExecutor`: every ready node at once, a node's
children as soon as it is expanded), and one process can instead
(:class:`~ctxtree.tree.local_executor.InProcessExecutor`). A rerun on the same run directory
continues where it stopped: finished nodes are kept and Tune's experiment is resumed
(interrupted trials resume from their checkpoints).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import ray

from ctxtree.config import JobConfig
from ctxtree.config.checks import check_tree
from ctxtree.envs.contexts import ContextSet, sample_contexts
from ctxtree.envs.effects import check_effects
from ctxtree.ray_session import start_ray
from ctxtree.training.algorithm import check_algorithm_config
from ctxtree.training.resources import require_cluster_fits
from ctxtree.tree.algorithm1 import Algorithm1, NodeExecutor, SideWork, grow
from ctxtree.tree.node import NodeRecord, NodeStatus
from ctxtree.tree.progress import log
from ctxtree.tree.store import TreeState, TreeStore
from ctxtree.tree.tune_executor import TuneExecutor

ROOT_ID = "0"


class ExecutorFactory(Protocol):
    """Makes the executor that trains one run's nodes."""

    def __call__(
        self, *, job: JobConfig, store: TreeStore, contexts: ContextSet
    ) -> NodeExecutor: ...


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


def run_job(
    job: JobConfig,
    run_dir: str,
    *,
    address: str | None = None,
    executor: ExecutorFactory = TuneExecutor,
    side: SideWork | None = None,
) -> RunOutcome:
    """Run Algorithm 1 for ``job`` into ``run_dir`` (resuming a run of the same job there).

    Args:
        executor: what trains the nodes (Tune's experiment; the in-process one for tests).
        side: trials to run beside the tree on the CPUs it leaves idle (a comparison cell's
            baselines; :mod:`ctxtree.tree.side_work`); they record their own outcomes.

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
    require_cluster_fits(job, contexts, ray.cluster_resources())
    tree = Algorithm1(job=job, store=store, contexts=contexts, state=state)
    try:
        grow(tree, executor(job=job, store=store, contexts=contexts), side=side)
    except Exception:
        if _storage_error(tree, side) is None:
            raise  # else Tune failed on the storage too: its fault below
    fault = _storage_error(tree, side)
    if fault is not None:
        raise fault
    if not tree.finished() or (side is not None and not side.finished()):
        pending = ", ".join(n.node_id for n in state.pending()) or "none"
        raise RuntimeError(f"the tree's executor ended early (pending: {pending})")
    return _outcome(store, state)


def _storage_error(tree: Algorithm1, side: SideWork | None) -> Exception | None:
    """A full or unreachable storage that stopped the tree or its side work."""
    return tree.storage_error or (side.storage_error if side is not None else None)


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
