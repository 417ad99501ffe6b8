"""What one trial reserves (``training.resources``), and whether the Ray cluster can give it.

Every trial (tree node, baseline, continued parent) is one Ray placement group: RLlib's own
resource request for the job's config, so the env runner and learner actors the algorithm
starts land inside what the trial reserved. A request no node of the cluster can hold would
leave Tune waiting forever; :func:`require_cluster_fits` refuses it before anything trains.
"""

from __future__ import annotations

from typing import cast

from ray.rllib.algorithms.algorithm import Algorithm
from ray.tune.execution.placement_groups import PlacementGroupFactory

from ctxtree.config import ConfigError, JobConfig
from ctxtree.envs.contexts import ContextSet
from ctxtree.training.algorithm import build_algorithm_config


def trial_resources(job: JobConfig, contexts: ContextSet) -> PlacementGroupFactory:
    """RLlib's request for one policy of ``job``: the trial's own bundle (CPUs, and the local
    learner's GPUs), one bundle per remote env runner, one per remote learner."""
    config = build_algorithm_config(job=job, contexts=contexts)
    algo_class = cast(type[Algorithm], config.algo_class)
    return cast(PlacementGroupFactory, algo_class.default_resource_request(config))


def describe(request: PlacementGroupFactory) -> str:
    """``2 CPU, 1 GPU in 3 bundles`` for one trial's request."""
    total = request.required_resources
    gpus = f", {total['GPU']:g} GPU" if total.get("GPU") else ""
    return f"{total.get('CPU', 0):g} CPU{gpus} in {len(request.bundles)} bundle(s)"


def require_cluster_fits(
    job: JobConfig, contexts: ContextSet, cluster: dict[str, float]
) -> PlacementGroupFactory:
    """One trial's request, refused when the cluster's totals (``ray.cluster_resources()``)
    cannot hold it even alone.

    Raises:
        ConfigError: naming the ``training.resources`` field that asks for too much.
    """
    request = trial_resources(job, contexts)
    total = request.required_resources
    resources = job.training.resources
    if total.get("GPU", 0) > cluster.get("GPU", 0):
        raise ConfigError(
            "training.resources.gpus_per_learner",
            resources.gpus_per_learner,
            f"one trial needs {total['GPU']:g} GPU; the Ray cluster has "
            f"{cluster.get('GPU', 0):g} (set it to 0 to train on CPU)",
        )
    if total.get("CPU", 0) > cluster.get("CPU", 0):
        field, value = "cpus_per_trial", resources.cpus_per_trial
        if job.training.num_env_runners:
            field, value = "cpus_per_env_runner", resources.cpus_per_env_runner
        raise ConfigError(
            f"training.resources.{field}",
            value,
            f"one trial needs {describe(request)} with training.num_env_runners="
            f"{job.training.num_env_runners} and num_learners={resources.num_learners}; the "
            f"Ray cluster has {cluster.get('CPU', 0):g} CPU",
        )
    return request


def resources_line(job: JobConfig, contexts: ContextSet) -> str:
    """What ``ctxtree validate`` prints: the fields and what one trial reserves from them."""
    r, runners = job.training.resources, job.training.num_env_runners
    where = f"{r.gpus_per_learner:g} GPU per learner" if r.gpus_per_learner else "learners on CPU"
    return (
        f"per trial {describe(trial_resources(job, contexts))}: its process {r.cpus_per_trial} "
        f"CPU, {runners} remote env runner(s) x {r.cpus_per_env_runner} CPU, "
        f"{r.num_learners} remote learner(s), {where}"
    )
