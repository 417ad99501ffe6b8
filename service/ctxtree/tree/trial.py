"""The Tune trainable of one tree node: an RLlib algorithm with the F1 critic on its contexts.

One call trains one node: it builds the job's algorithm on the node's members, optionally
starts from the parent's weights (``init: parent``; the context statistics stay the child's
own), resumes from Tune's last checkpoint after an interruption, and reports every
iteration (env steps, return, start/now times, node ip) with a checkpoint every few
iterations and at the end.
"""

from __future__ import annotations

import os
import tempfile
import time
from typing import Any

import ray
from ray import tune
from ray.rllib.core import DEFAULT_MODULE_ID
from ray.tune import Checkpoint

from ctxtree.config import JobConfig
from ctxtree.envs.contexts import ContextSet
from ctxtree.training.algorithm import build_algorithm_config, train_policy
from ctxtree.training.policy import load_module

CHECKPOINT_EVERY = 5
# Fault injection for tests and drills: comma-separated node ids whose trials raise at start.
FAULT_ENV = "CTXTREE_FAULT_NODES"
# Buffers that describe the child's own data and must not come from the parent.
OWN_BUFFERS = ("context_norm.", "state_moment")


def _init_from_parent(algo: Any, parent_checkpoint: str) -> None:
    """Copy the parent's network weights into the learner, keep the child's statistics."""
    parent = load_module(parent_checkpoint).state_dict()
    weights = {k: v for k, v in parent.items() if not k.startswith(OWN_BUFFERS)}

    def load(learner: Any) -> None:
        learner.module[DEFAULT_MODULE_ID].load_state_dict(weights, strict=False)

    algo.learner_group.foreach_learner(load)
    algo.env_runner_group.sync_weights(
        from_worker_or_learner_group=algo.learner_group, inference_only=True
    )


def _report(algo: Any, row: dict[str, float], extra: dict[str, Any], *, final: bool) -> None:
    metrics = {**row, **extra, "now": time.time(), "final": final}
    if final or int(row["iteration"]) % CHECKPOINT_EVERY == 0:
        with tempfile.TemporaryDirectory() as tmp:
            algo.save_to_path(tmp)
            tune.report(metrics, checkpoint=Checkpoint.from_directory(tmp))
    else:
        tune.report(metrics)


def train_node(
    config: dict[str, Any],
    *,
    job_data: dict[str, Any],
    contexts_payload: dict[str, Any],
    plan: dict[str, dict[str, Any]],
) -> None:
    """Tune function trainable for the node ``config["node_id"]``.

    Args:
        job_data: the validated job (JSON form).
        contexts_payload: the whole context set (ContextSet.to_payload()).
        plan: node id -> {"context_ids", "parent_checkpoint", optional "architecture"
            (default "f1") and "env_steps" (default: the tree's per-node budget)} for the
            nodes of this Tuner.
    """
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if config["node_id"] in os.environ.get(FAULT_ENV, "").split(","):
        raise RuntimeError(f"fault injected into node {config['node_id']} ({FAULT_ENV})")
    job = JobConfig.model_validate(job_data)
    node = plan[config["node_id"]]
    contexts = ContextSet.from_payload(contexts_payload).subset(node["context_ids"])
    extra = {
        "node_id": config["node_id"],
        "trial_start": time.time(),
        "ray_node_id": ray.get_runtime_context().get_node_id(),
        "pid": os.getpid(),
    }
    architecture = node.get("architecture", "f1")  # Algorithm 1's nodes; baselines use f0
    algo = build_algorithm_config(job=job, contexts=contexts, architecture=architecture)
    algo = algo.build_algo()
    try:
        checkpoint = tune.get_checkpoint()
        if checkpoint is not None:
            algo.restore_from_path(checkpoint.path)
        elif node.get("parent_checkpoint"):
            _init_from_parent(algo, node["parent_checkpoint"])
        budget = node.get("env_steps") or node_budget(job)
        last: dict[str, float] = {}

        def progress(row: dict[str, float]) -> None:
            last.update(row)
            done = row["env_steps"] >= budget or _reached(job, row)
            if not done:
                _report(algo, row, extra, final=False)

        result = train_policy(
            algo, env_steps=budget, progress=progress, stop_return=job.tree.stop_return
        )
        final = {**last, "return_mean": result.return_mean}
        _report(algo, final, extra, final=True)
    finally:
        algo.stop()


def node_budget(job: JobConfig, n_contexts: int | None = None) -> int:
    """Env steps of a policy on ``n_contexts`` contexts (None: all of them).

    The tree's per-node budget (else training.env_steps), scaled by the share of contexts
    under ``tree.budget: proportional``.
    """
    full = job.tree.env_steps or job.training.env_steps
    if job.tree.budget == "equal" or n_contexts is None:
        return full
    return max(1, round(full * n_contexts / job.contexts.n))


def _reached(job: JobConfig, row: dict[str, float]) -> bool:
    stop = job.tree.stop_return
    return stop is not None and row["return_mean"] >= stop


def level_trainable(*, job: JobConfig, contexts: ContextSet, plan: dict[str, dict[str, Any]]):
    """:func:`train_node` bound to a level's job, contexts and plan, at 1 CPU per trial."""
    return tune.with_resources(
        tune.with_parameters(
            train_node,
            job_data=job.model_dump(mode="json", by_alias=True),
            contexts_payload=contexts.to_payload(),
            plan=plan,
        ),
        {"cpu": 1},
    )
