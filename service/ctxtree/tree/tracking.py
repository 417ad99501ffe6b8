"""Tune's experiment-tracker callbacks for a job's ``tracking`` section (MLflow or W&B)."""

from __future__ import annotations

from ray.tune import Callback

from ctxtree.config import JobConfig


def tracker_callbacks(job: JobConfig, *, group: str) -> list[Callback]:
    """The tracker callback of ``job`` (none without a ``tracking`` section).

    Args:
        group: what the Tuner trains (``tree``, ``baselines``), logged as the runs' group
            (W&B) or tag (MLflow), so one job's trials can be told apart in the tracker.
    """
    cfg = job.tracking
    if cfg is None:
        return []
    project = cfg.project or job.name
    if cfg.logger == "mlflow":
        from ray.air.integrations.mlflow import MLflowLoggerCallback

        return [
            MLflowLoggerCallback(
                tracking_uri=cfg.uri,
                experiment_name=project,
                tags={"ctxtree.job": job.name, "ctxtree.group": group},
                save_artifact=False,
            )
        ]
    from ray.air.integrations.wandb import WandbLoggerCallback

    return [WandbLoggerCallback(project=project, group=f"{job.name}/{group}")]
