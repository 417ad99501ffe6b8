"""The Tune trial of one policy: what it trains (:class:`TrialPlan`) and the trainable itself.

Every policy ctxtree compares is one trial: Algorithm 1's nodes and every baseline policy.
A :class:`TrialPlan` says what the trial trains on, where it starts from, its budget (decided
by :func:`node_budget`, the one place that knows the budget rules), its critic architecture
and its early stop. A trial gets its plan from a :class:`PlanSource`: the baselines' plans
are fixed when their Tuner is made (:class:`FixedPlans`); a tree node's plan is read from the
run's store when its trial starts (:class:`StoredPlans`), since the tree's one experiment
starts before its nodes exist. :func:`train_node` builds the job's algorithm on the planned
contexts, optionally starts from the parent's weights (``init: parent``; the context
statistics stay the child's own), resumes from Tune's last checkpoint after an interruption,
and reports every iteration to its :class:`TrialSession` (Tune's, or the in-process
executor's) with a checkpoint every few iterations and at the end; each checkpoint holds the
training curve so far (:func:`read_curve`).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import pyarrow.fs as pafs
import ray
from ray import tune
from ray.rllib.algorithms.algorithm import Algorithm
from ray.rllib.core import DEFAULT_MODULE_ID
from ray.train import Checkpoint

from ctxtree.config import JobConfig
from ctxtree.config.training import Architecture
from ctxtree.envs.contexts import ContextSet
from ctxtree.faults import fail_if_injected
from ctxtree.training.algorithm import build_algorithm_config, learner_group_of, train_policy
from ctxtree.training.policy import load_module, require_checkpoint
from ctxtree.training.resources import trial_resources
from ctxtree.tree.node import NodeRecord, NodeRole, NodeStatus
from ctxtree.tree.store import TreeState, TreeStore

CHECKPOINT_EVERY = 5
CURVE_FILE = "curve.json"
"""In every trial checkpoint: the rows reported so far, across restores."""
# Buffers that describe the child's own data and must not come from the parent.
OWN_BUFFERS = ("context_norm.", "state_moment")


@dataclass(frozen=True)
class TrialPlan:
    """What one trial trains: its contexts, starting point, budget, critic and early stop."""

    node_id: str
    context_ids: tuple[int, ...]
    env_steps: int
    """Budget in env steps (training stops at the first iteration reaching it), counted as
    the algorithm counts them: those of a restored checkpoint (``restore_from``) included."""
    architecture: Architecture = "f1"
    """f1 for Algorithm 1's nodes; the baselines' critic is the experiment's choice."""
    parent_checkpoint: str | None = None
    """Start from these weights (``tree.init: parent``); None starts from scratch."""
    restore_from: str | None = None
    """Restore the whole algorithm (weights, optimiser, counters) from this checkpoint and
    train on: a node's next stage, or a continuation of its parent."""
    own_curve: bool = False
    """The restored checkpoint is this node's own: its training curve goes on."""
    stop_return: float | None = None
    """Stop early once the smoothed training return reaches this."""
    seed: int | None = None
    """The trial's training seed; None: ``training.seed``."""


def node_budget(job: JobConfig, n_contexts: int | None = None) -> int:
    """Env steps of a policy on ``n_contexts`` contexts (None: all of them).

    The tree's per-node budget (else ``training.env_steps``), scaled by the share of
    contexts under ``tree.budget: proportional`` and then raised to ``tree.min_node_steps``
    (so that small clusters do not starve).
    """
    full = job.tree.env_steps or job.training.env_steps
    if job.tree.budget == "equal" or n_contexts is None:
        return full
    return max(job.tree.min_node_steps, round(full * n_contexts / job.contexts.n))


def plan_trial(
    job: JobConfig,
    *,
    node_id: str,
    members: list[int],
    architecture: Architecture = "f1",
    parent_checkpoint: str | None = None,
    restore_from: str | None = None,
    env_steps: int | None = None,
) -> TrialPlan:
    """The plan of one policy of ``job`` on ``members``.

    Args:
        restore_from: an algorithm checkpoint to train on from (``env_steps`` then counts
            its env steps too).
        env_steps: a budget that overrides the tree's rule (the fair-budget base's).
    """
    return TrialPlan(
        node_id=node_id,
        context_ids=tuple(int(c) for c in members),
        env_steps=env_steps if env_steps is not None else node_budget(job, len(members)),
        architecture=architecture,
        parent_checkpoint=parent_checkpoint,
        restore_from=restore_from,
        stop_return=job.tree.stop_return,
    )


def node_plan(job: JobConfig, node: NodeRecord, state: TreeState) -> TrialPlan:
    """What the trial of an Algorithm 1 node trains on, where it starts from and to how many
    env steps: its stage's target (``target_steps``, else its budget) after ``start_steps``.

    A node with a checkpoint trains on from it (the rest of a budget judged early); a
    continuation without one, or a child under ``tree.init: continue``, restores its
    parent's algorithm; otherwise a child starts from scratch or from its parent's weights
    (``tree.init``).
    """
    parent = state.nodes.get(node.parent_id) if node.parent_id else None
    restore = node.checkpoint
    continues = node.role == NodeRole.CONTINUATION or job.tree.init == "continue"
    if restore is None and continues and parent is not None:
        restore = parent.trained_checkpoint()
    init = parent.checkpoint if (parent and job.tree.init == "parent" and not restore) else None
    target = node.target_steps or node_budget(job, len(node.members))
    return TrialPlan(
        node_id=node.node_id,
        context_ids=tuple(int(c) for c in node.members),
        env_steps=node.start_steps + target,
        parent_checkpoint=init,
        restore_from=restore,
        own_curve=node.checkpoint is not None,
        stop_return=job.tree.stop_return,
        seed=node.seed,
    )


class PlanSource(Protocol):
    """Where a trial finds its plan by its node id."""

    def plan(self, node_id: str) -> TrialPlan | None:
        """The node's plan; None when there is nothing (left) to train for it."""
        ...


@dataclass(frozen=True)
class FixedPlans:
    """Plans known when the Tuner is made (the baselines)."""

    plans: Mapping[str, TrialPlan]

    def plan(self, node_id: str) -> TrialPlan | None:
        return self.plans[node_id]


@dataclass(frozen=True)
class StoredPlans:
    """A tree node's plan read from the run's store as its trial starts.

    None for a node the store no longer holds as pending: a trial Tune resumed after a kill
    although the driver had already recorded its node (Tune's experiment state lags the
    store by up to one save), so that a recorded node is never trained again.
    """

    job: JobConfig
    run_dir: str

    def plan(self, node_id: str) -> TrialPlan | None:
        state = TreeStore(self.run_dir).read_nodes()
        node = state.nodes.get(node_id)
        if node is None or node.status != NodeStatus.PENDING:
            return None
        return node_plan(self.job, node, state)


def read_curve(checkpoint: Checkpoint) -> list[dict[str, float]]:
    """The training curve stored in a trial checkpoint (empty for one without it)."""
    path = f"{checkpoint.path.rstrip('/')}/{CURVE_FILE}"
    fs = checkpoint.filesystem or pafs.LocalFileSystem()
    try:
        with fs.open_input_stream(path) as src:
            return json.loads(src.read().decode())
    except FileNotFoundError:
        return []


def _init_from_parent(algo: Algorithm, parent_checkpoint: str) -> None:
    """Copy the parent's network weights into the learner, keep the child's statistics."""
    parent = load_module(parent_checkpoint).state_dict()
    weights = {k: v for k, v in parent.items() if not k.startswith(OWN_BUFFERS)}

    def load(learner: Any) -> None:
        learner.module[DEFAULT_MODULE_ID].load_state_dict(weights, strict=False)

    learners = learner_group_of(algo)
    learners.foreach_learner(load)
    runners = algo.env_runner_group
    if runners is not None:
        runners.sync_weights(from_worker_or_learner_group=learners, inference_only=True)


def _process_start() -> float:
    """When this process started (epoch seconds; Linux's /proc), else NaN: what a node's
    first trial in a fresh process pays before ``trial_start`` (boot, imports) is read off it."""
    try:
        with open("/proc/self/stat") as f:
            ticks = int(f.read().rpartition(")")[2].split()[19])  # field 22: starttime
        with open("/proc/stat") as f:
            boot = next(float(line.split()[1]) for line in f if line.startswith("btime"))
    except (OSError, ValueError, StopIteration):
        return float("nan")
    return boot + ticks / os.sysconf("SC_CLK_TCK")


class TrialSession(Protocol):
    """Where a trial reports and finds the checkpoint it resumes from."""

    def checkpoint(self) -> Checkpoint | None:
        """The checkpoint of an interrupted run of this trial, if any."""
        ...

    def report(self, metrics: dict[str, Any], checkpoint: Checkpoint | None) -> None:
        """One iteration's metrics, with a checkpoint (a directory the call may copy)."""
        ...


class TuneSession:
    """A trial inside Tune: Tune's report and restored checkpoint."""

    def checkpoint(self) -> Checkpoint | None:
        return tune.get_checkpoint()

    def report(self, metrics: dict[str, Any], checkpoint: Checkpoint | None) -> None:
        tune.report(metrics, checkpoint=checkpoint)


def _report(
    algo: Algorithm,
    metrics: dict[str, Any],
    *,
    curve: list[dict[str, float]],
    final: bool,
    session: TrialSession,
) -> None:
    """Report one iteration; every few, and at the end, with a checkpoint holding ``curve``."""
    metrics = {**metrics, "final": final}
    if final or int(metrics["iteration"]) % CHECKPOINT_EVERY == 0:
        with tempfile.TemporaryDirectory() as tmp:
            algo.save_to_path(tmp)
            with open(os.path.join(tmp, CURVE_FILE), "w") as out:
                json.dump(curve, out)
            session.report({**metrics, "now": time.time()}, Checkpoint.from_directory(tmp))
    else:
        session.report({**metrics, "now": time.time()}, None)


def _starting_point(
    algo: Algorithm, *, plan: TrialPlan, session: TrialSession
) -> list[dict[str, float]]:
    """Load where ``algo`` starts (this trial's own checkpoint after an interruption, the
    checkpoint the plan continues, or the parent's weights); returns the curve so far."""
    checkpoint = session.checkpoint()
    if checkpoint is not None:
        algo.restore_from_path(checkpoint.path, filesystem=checkpoint.filesystem)
        return read_curve(checkpoint)
    if plan.restore_from:
        fs, inside = require_checkpoint(plan.restore_from)
        algo.restore_from_path(inside, filesystem=fs)
        return read_curve(Checkpoint(inside, filesystem=fs)) if plan.own_curve else []
    if plan.parent_checkpoint:
        _init_from_parent(algo, plan.parent_checkpoint)
    return []


def train_node(
    config: dict[str, Any],
    *,
    job: JobConfig,
    contexts: ContextSet,
    plans: PlanSource,
    session: TrialSession | None = None,
) -> None:
    """Tune function trainable for the node ``config["node_id"]``.

    Args:
        job: the validated job.
        contexts: the whole context set; the trial trains on its plan's subset.
        plans: where the node's plan comes from; a node without one returns at once
            without reporting.
        session: where it reports (None: Tune's; the in-process executor passes its own).
    """
    session = session or TuneSession()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    plan = plans.plan(config["node_id"])
    if plan is None:
        return
    fail_if_injected(plan.node_id)
    extra = {
        "node_id": plan.node_id,
        "trial_start": time.time(),
        "ray_node_id": ray.get_runtime_context().get_node_id(),
        "pid": os.getpid(),
        "process_start": _process_start(),
        "proposed_at": float(config.get("proposed_at", math.nan)),
        "budget_env_steps": plan.env_steps,
    }
    algo = build_algorithm_config(
        job=job,
        contexts=contexts.subset(list(plan.context_ids)),
        architecture=plan.architecture,
        seed=plan.seed,
    ).build_algo()
    try:
        curve = _starting_point(algo, plan=plan, session=session)
        earlier = len(curve)
        extra["train_start"] = time.time()  # the node's overhead ends here and resumes at train_end

        def progress(row: dict[str, float], *, final: bool) -> None:
            curve.append({**row, "iteration": float(earlier + row["iteration"])})
            if not final:
                _report(algo, {**curve[-1], **extra}, curve=curve, final=False, session=session)

        result = train_policy(
            algo, env_steps=plan.env_steps, progress=progress, stop_return=plan.stop_return
        )
        final = {**curve[-1], "return_mean": result.return_mean, **extra, "train_end": time.time()}
        _report(algo, final, curve=curve, final=True, session=session)
    finally:
        algo.stop()


def trial_trainable(*, job: JobConfig, contexts: ContextSet, plans: PlanSource):
    """:func:`train_node` bound to one Tuner's job, contexts and plans; each trial reserves
    ``training.resources`` (:func:`~ctxtree.training.resources.trial_resources`)."""
    return tune.with_resources(
        tune.with_parameters(train_node, job=job, contexts=contexts, plans=plans),
        trial_resources(job, contexts),
    )
