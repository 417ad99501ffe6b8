"""Tune's experiment-tracker callbacks for a job's ``tracking`` section (MLflow or W&B).

A comparison cell's baselines train as side trials of its tree's experiment
(:mod:`ctxtree.tree.side_work`), so one experiment holds two groups of runs: each trial is
logged under its own (:class:`TrialGroups`), read when the trial starts.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ray.tune import Callback

from ctxtree.config import JobConfig


@dataclass(frozen=True)
class TrialGroups:
    """The tracker group of each trial of an experiment: ``side`` for the side trials
    (their node ids in ``side_ids``), ``default`` for the rest."""

    default: str
    side: str | None = None
    side_ids: frozenset[str] = frozenset()

    def of(self, trial: Any) -> str:
        """The group of a Tune trial (by its ``node_id``)."""
        node_id = trial.config.get("node_id") if trial is not None else None
        return self.side if self.side is not None and node_id in self.side_ids else self.default


def trial_groups(
    run_uri: str, *, side_uri: str | None = None, side_ids: frozenset[str] = frozenset()
) -> TrialGroups:
    """The groups of an experiment's trials, named by the last two parts of the run
    directories (``ppo-seed0/algo1``, ``ppo-seed0/baselines``, ``runs/toy``): the run's,
    and its side work's (``side_uri``) for the trials ``side_ids``."""

    def name(uri: str) -> str:
        return "/".join(uri.rstrip("/").split("/")[-2:])

    side = None if side_uri is None else name(side_uri)
    return TrialGroups(default=name(run_uri), side=side, side_ids=side_ids)


def tracker_callbacks(job: JobConfig, *, groups: TrialGroups) -> list[Callback]:
    """The tracker callback of ``job`` (none without a ``tracking`` section).

    Args:
        groups: the group of each trial (``<cell>/algo1``, ``<cell>/baselines``, the run),
            logged as the run's group (W&B) or tag (MLflow), so one job's trials can be told
            apart in the tracker.
    """
    cfg = job.tracking
    if cfg is None:
        return []
    from ctxtree.tree.grouped_trackers import GroupedMLflow, GroupedWandb

    project = cfg.project or job.name
    if cfg.logger == "mlflow":
        return [
            GroupedMLflow(
                groups.of,
                tracking_uri=cfg.uri,
                experiment_name=project,
                tags={"ctxtree.job": job.name},
                save_artifact=False,
            )
        ]
    return [GroupedWandb(groups.of, job_name=job.name, project=project)]
