"""The Tune trial of one policy: what it trains (:class:`TrialPlan`) and the trainable itself.

Every policy ctxtree compares is one trial: Algorithm 1's nodes and every baseline policy.
A :class:`TrialPlan` says what the trial trains on, where it starts from, its budget (decided
by :func:`node_budget`, the one place that knows the budget rules), its critic architecture
and its early stop. :func:`train_node` builds the job's algorithm on the planned contexts,
optionally starts from the parent's weights (``init: parent``; the context statistics stay
the child's own), resumes from Tune's last checkpoint after an interruption, and reports
every iteration with a checkpoint every few iterations and at the end.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import ray
from ray import tune
from ray.rllib.algorithms.algorithm import Algorithm
from ray.rllib.core import DEFAULT_MODULE_ID
from ray.tune import Checkpoint

from ctxtree.config import JobConfig
from ctxtree.config.training import Architecture
from ctxtree.envs.contexts import ContextSet
from ctxtree.training.algorithm import build_algorithm_config, learner_group_of, train_policy
from ctxtree.training.policy import load_module

CHECKPOINT_EVERY = 5
# Fault injection for tests and drills: comma-separated node ids whose trials raise at start.
FAULT_ENV = "CTXTREE_FAULT_NODES"
# Buffers that describe the child's own data and must not come from the parent.
OWN_BUFFERS = ("context_norm.", "state_moment")


@dataclass(frozen=True)
class TrialPlan:
    """What one trial trains: its contexts, starting point, budget, critic and early stop."""

    node_id: str
    context_ids: tuple[int, ...]
    env_steps: int
    """Budget in env steps (training stops at the first iteration reaching it)."""
    architecture: Architecture = "f1"
    """f1 for Algorithm 1's nodes; the baselines' critic is the experiment's choice."""
    parent_checkpoint: str | None = None
    """Start from these weights (``tree.init: parent``); None starts from scratch."""
    stop_return: float | None = None
    """Stop early once the smoothed training return reaches this."""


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
    env_steps: int | None = None,
) -> TrialPlan:
    """The plan of one policy of ``job`` on ``members``.

    Args:
        env_steps: a budget that overrides the tree's rule (the fair-budget base's).
    """
    return TrialPlan(
        node_id=node_id,
        context_ids=tuple(int(c) for c in members),
        env_steps=env_steps if env_steps is not None else node_budget(job, len(members)),
        architecture=architecture,
        parent_checkpoint=parent_checkpoint,
        stop_return=job.tree.stop_return,
    )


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


def _report(algo: Algorithm, metrics: dict[str, Any], *, final: bool) -> None:
    metrics = {**metrics, "now": time.time(), "final": final}
    if final or int(metrics["iteration"]) % CHECKPOINT_EVERY == 0:
        with tempfile.TemporaryDirectory() as tmp:
            algo.save_to_path(tmp)
            tune.report(metrics, checkpoint=Checkpoint.from_directory(tmp))
    else:
        tune.report(metrics)


def train_node(
    config: dict[str, Any],
    *,
    job: JobConfig,
    contexts: ContextSet,
    plans: Mapping[str, TrialPlan],
) -> None:
    """Tune function trainable for the node ``config["node_id"]``.

    Args:
        job: the validated job.
        contexts: the whole context set; the trial trains on its plan's subset.
        plans: node id -> plan, for the nodes of this Tuner.
    """
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    plan = plans[config["node_id"]]
    if plan.node_id in os.environ.get(FAULT_ENV, "").split(","):
        raise RuntimeError(f"fault injected into node {plan.node_id} ({FAULT_ENV})")
    extra = {
        "node_id": plan.node_id,
        "trial_start": time.time(),
        "ray_node_id": ray.get_runtime_context().get_node_id(),
        "pid": os.getpid(),
    }
    algo = build_algorithm_config(
        job=job, contexts=contexts.subset(list(plan.context_ids)), architecture=plan.architecture
    ).build_algo()
    try:
        checkpoint = tune.get_checkpoint()
        if checkpoint is not None:
            algo.restore_from_path(checkpoint.path, filesystem=checkpoint.filesystem)
        elif plan.parent_checkpoint:
            _init_from_parent(algo, plan.parent_checkpoint)

        def progress(row: dict[str, float], *, final: bool) -> None:
            if not final:
                _report(algo, {**row, **extra}, final=False)

        result = train_policy(
            algo, env_steps=plan.env_steps, progress=progress, stop_return=plan.stop_return
        )
        final = {**result.history[-1], "return_mean": result.return_mean, **extra}
        _report(algo, final, final=True)
    finally:
        algo.stop()


def trial_trainable(*, job: JobConfig, contexts: ContextSet, plans: list[TrialPlan]):
    """:func:`train_node` bound to one Tuner's job, contexts and plans, at 1 CPU per trial."""
    return tune.with_resources(
        tune.with_parameters(
            train_node, job=job, contexts=contexts, plans={p.node_id: p for p in plans}
        ),
        {"cpu": 1},
    )
