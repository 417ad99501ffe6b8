"""What every Tuner of a run shares: its run config (storage, callbacks, retries), and how a
finished trial is copied into its node; plus the Tuner of a fixed set of policies (the
baselines: they do not depend on each other, so one Tuner trains them all at once).
"""

from __future__ import annotations

from typing import Any

from ray import tune
from ray.train import Checkpoint
from ray.tune import Callback

from ctxtree.config import JobConfig
from ctxtree.envs.contexts import ContextSet
from ctxtree.integrity import checkpoint_digest
from ctxtree.interrupts import tune_running
from ctxtree.run_dir import RunDir, location_of
from ctxtree.storage_errors import storage_fault
from ctxtree.tree.node import NodeRecord, NodeStatus
from ctxtree.tree.progress import TrialProgress, log
from ctxtree.tree.store import TreeState, TreeStore
from ctxtree.tree.tracking import TrialGroups, tracker_callbacks, trial_groups
from ctxtree.tree.trial import FixedPlans, TrialPlan, read_curve, trial_trainable
from ctxtree.tree.tune_logs import storage_noise_muted

POLICIES_EXPERIMENT = "baselines"
"""The experiment of a fixed set of policies (the baselines), under ``<run_dir>/tune``."""


KEEP_CHECKPOINTS = 1
"""Checkpoints kept per trial (the last: a node's next stage and a resume need no other)."""


def trial_callbacks(
    job: JobConfig,
    store: TreeStore,
    *,
    groups: TrialGroups | None = None,
    extra: tuple[Callback, ...] = (),
    progress_lines: bool = True,
) -> list[Callback]:
    """The callbacks of every experiment of a run: progress lines (unless a live view shows
    progress), the job's tracker (each trial under its group in ``groups``, by default the
    run's: "<cell>/algo1", "<cell>/baselines" or the run), then ``extra``."""
    lines = [TrialProgress()] if progress_lines else []
    tracked = groups or trial_groups(store.uri)
    return [*lines, *tracker_callbacks(job, groups=tracked), *extra]


def run_config(
    job: JobConfig, store: TreeStore, *, name: str, callbacks: tuple[Callback, ...] = ()
) -> tune.RunConfig:
    """The run config of the experiment ``name`` of a run: under ``<run_dir>/tune``, quiet,
    with :func:`trial_callbacks`, the job's retries and one checkpoint kept per trial."""
    return tune.RunConfig(
        name=name,
        storage_path=store.run.tune_storage(),
        verbose=0,
        callbacks=trial_callbacks(job, store, extra=callbacks),
        failure_config=tune.FailureConfig(max_failures=job.tree.max_failures),
        checkpoint_config=tune.CheckpointConfig(num_to_keep=KEEP_CHECKPOINTS),
    )


def restorable(experiment: str) -> bool:
    """Whether Tune saved the state of ``experiment`` (a path or URI), so it can resume.

    Tune writes ``tuner.pkl`` when a Tuner is made and its experiment state only once it
    runs; a Tuner killed in between is started afresh (restoring it fails, and Tune then
    runs the restored Tuner with one sample).
    """
    names = RunDir(experiment).entries()
    return "tuner.pkl" in names and any(n.startswith("experiment_state-") for n in names)


def record_trial(
    node: NodeRecord,
    state: TreeState,
    *,
    checkpoint: Checkpoint | None,
    metrics: dict[str, Any],
    error: str | None,
) -> None:
    """Copy a trial's outcome into its node: done with its checkpoint and curve, or failed.

    A trial that ended without its final report (or a checkpoint) failed, whatever Tune says.
    """
    if error is not None or checkpoint is None or not metrics.get("final"):
        node.move_to(NodeStatus.FAILED)
        node.error = error or "the trial ended without its final report"
        log(f"node {node.node_id} failed: {node.error}")
        return
    earlier = node.wall_s if node.checkpoint is not None else 0.0  # an earlier stage's
    node.move_to(NodeStatus.DONE)
    node.checkpoint = location_of(checkpoint.path, checkpoint.filesystem)
    node.checkpoint_sha256 = checkpoint_digest(node.checkpoint)
    node.env_steps = int(metrics.get("env_steps", 0)) - node.start_steps
    node.final_return = float(metrics.get("return_mean", float("nan")))
    start, node.trial_end = float(metrics["trial_start"]), float(metrics["now"])
    node.wall_s = earlier + node.trial_end - start
    node.trial_start = node.trial_start if earlier else start
    node.ray_node_id = metrics.get("ray_node_id")
    # the checkpoint's curve is the whole trial's, across restores: it replaces any earlier
    state.history = [h for h in state.history if h["node_id"] != node.node_id]
    state.history += [
        {
            "node_id": node.node_id,
            "iteration": int(r["iteration"]),
            "env_steps": int(r["env_steps"]),
            "return_mean": float(r["return_mean"]),
            "wall_s": float(r["wall_s"]),
        }
        for r in read_curve(checkpoint)
    ]


def record_ended_trial(
    node: NodeRecord,
    state: TreeState,
    *,
    checkpoint: Checkpoint | None,
    metrics: dict[str, Any],
    error: str | None,
) -> Exception | None:
    """:func:`record_trial`, unless the trial ended on a full or unreachable storage: that is
    not the node's fault, so it stays pending for the rerun and the fault is returned."""
    fault = storage_fault(error)
    if fault is not None:
        return type(fault)(f"node {node.node_id}'s trial: {fault}")
    record_trial(node, state, checkpoint=checkpoint, metrics=metrics, error=error)
    return None


def policies_tuner(
    *,
    job: JobConfig,
    store: TreeStore,
    contexts: ContextSet,
    nodes: list[NodeRecord],
    plans: list[TrialPlan],
) -> tune.Tuner:
    """The Tuner of a fixed set of policies; restored when an earlier run was interrupted."""
    trainable = trial_trainable(
        job=job, contexts=contexts, plans=FixedPlans({p.node_id: p for p in plans})
    )
    experiment = f"{store.run.tune_storage()}/{POLICIES_EXPERIMENT}"
    # Tune's tuner.pkl leaves the param space out, so it is given again
    param_space = {"node_id": tune.grid_search([n.node_id for n in nodes])}
    if restorable(experiment):
        log(f"restoring interrupted trials from {experiment}")
        return tune.Tuner.restore(
            experiment,
            trainable=trainable,
            param_space=param_space,
            resume_unfinished=True,
            resume_errored=True,
        )
    config = run_config(job, store, name=POLICIES_EXPERIMENT)
    # a trial runs in the process of an ended one, as the tree's nodes do (no process start)
    reuse = tune.TuneConfig(reuse_actors=True)
    return tune.Tuner(trainable, param_space=param_space, run_config=config, tune_config=reuse)


def train_policies(
    *,
    job: JobConfig,
    store: TreeStore,
    contexts: ContextSet,
    nodes: list[NodeRecord],
    state: TreeState,
    plans: list[TrialPlan],
) -> None:
    """Train ``nodes`` (one plan each) as the trials of one Tuner; record what each spent."""
    log(
        f"training {len(nodes)} polic{'y' if len(nodes) == 1 else 'ies'}: "
        + ", ".join(f"{n.node_id} ({n.n_contexts} contexts)" for n in nodes)
    )
    tuner = policies_tuner(job=job, store=store, contexts=contexts, nodes=nodes, plans=plans)
    with tune_running(), storage_noise_muted():
        results = tuner.fit()
    by_node = {(results[i].config or {}).get("node_id"): results[i] for i in range(len(results))}
    for node in nodes:
        result = by_node.get(node.node_id)
        if result is None:
            record_trial(node, state, checkpoint=None, metrics={}, error="trial did not run")
        else:
            error = None if result.error is None else repr(result.error)
            record_trial(
                node, state, checkpoint=result.checkpoint, metrics=result.metrics or {}, error=error
            )
