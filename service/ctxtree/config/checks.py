"""Cross-section checks a job's schema alone cannot express (the tree against N, methods,
installed trackers)."""

from __future__ import annotations

from ctxtree.config.base import ConfigError
from ctxtree.config.job import JobConfig
from ctxtree.config.tracking import missing_package


def check_tree(job: JobConfig) -> None:
    """The clustering and tree settings must be satisfiable by the job's N contexts.

    Checked by ``ctxtree validate`` and before Algorithm 1 runs (a job trained only as one
    policy, e.g. with ``ctxtree train``, may have fewer contexts than a split needs).
    """
    n, k, size = job.contexts.n, job.clustering.k, job.tree.min_cluster_size
    if k is not None and k > n:
        raise ConfigError("clustering.k", k, f"exceeds the number of contexts n = {n}")
    if 2 * size > n or (k is not None and k * size > n):
        parts = k or 2
        raise ConfigError(
            "tree.min_cluster_size",
            size,
            f"no split of n = {n} contexts into {parts} clusters can meet it",
        )
    check_judgement(job)


def check_judgement(job: JobConfig) -> None:
    """The settings of a split's judgement need ``tree.prune`` (they say how it judges)."""
    tree = job.tree
    if tree.continuations > 1 and tree.judge_against == "parent":
        raise ConfigError(
            "tree.continuations", tree.continuations, "needs tree.judge_against: continued or best"
        )
    if tree.noise_margin == "spread" and tree.continuations < 2:
        raise ConfigError(
            "tree.noise_margin", tree.noise_margin, "needs tree.continuations >= 2 (a spread)"
        )
    if tree.probe_at is not None and tree.probe_at >= tree.judge_at:
        raise ConfigError(
            "tree.probe_at",
            tree.probe_at,
            f"must be below tree.judge_at ({tree.judge_at:g}); null for no probe",
        )
    if tree.prune:
        return
    for name in ("judge_against", "judge_at", "probe_at", "undo", "net_gain_test", "keep_child"):
        value = getattr(tree, name)
        if name == "probe_at" and value is None:  # no probe: what prune off means
            continue
        if value != type(tree).model_fields[name].default:  # a stored job sets every field
            raise ConfigError(f"tree.{name}", value, "needs tree.prune: true")


def check_budget(job: JobConfig) -> None:
    """``tree.min_node_steps`` must not exceed the per-node budget it is a floor under."""
    full = job.tree.env_steps or job.training.env_steps
    if job.tree.min_node_steps > full:
        raise ConfigError(
            "tree.min_node_steps",
            job.tree.min_node_steps,
            f"exceeds the per-node budget of {full} env steps",
        )


def check_experiment(job: JobConfig) -> None:
    """The experiment's methods must be runnable on the job (oracle needs true groups)."""
    exp = job.experiment
    if exp is None or exp.methods is None:
        return
    if "oracle" in exp.methods and not job.contexts.groups:
        raise ConfigError(
            "experiment.methods", exp.methods, "oracle needs true groups (contexts.groups)"
        )
    if "base_fair" in exp.methods and "algo1" not in exp.methods:
        raise ConfigError(
            "experiment.methods", exp.methods, "base_fair needs algo1 (its budget is algo1's)"
        )


def check_tracking(job: JobConfig) -> None:
    """A tracker's package must be installed before any training starts."""
    if job.tracking is None:
        return
    package = missing_package(job.tracking)
    if package is not None:
        raise ConfigError(
            "tracking.logger",
            job.tracking.logger,
            f"needs the {package} package, which is not installed (pip install {package})",
        )
