"""Ray's MLflow and W&B callbacks, each trial logged under its own group (``group_of``, as
:meth:`ctxtree.tree.tracking.TrialGroups.of` gives it).

Imported only when a job has a ``tracking`` section: Ray's MLflow integration takes about a
second to import.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ray.air.integrations.mlflow import MLflowLoggerCallback
from ray.air.integrations.wandb import WandbLoggerCallback


class GroupedMLflow(MLflowLoggerCallback):
    """MLflow's callback with the trial's group as its ``ctxtree.group`` tag."""

    def __init__(self, group_of: Callable[[Any], str], **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.group_of = group_of

    def log_trial_start(self, trial: Any) -> None:
        self.tags = {**(self.tags or {}), "ctxtree.group": self.group_of(trial)}
        super().log_trial_start(trial)


class GroupedWandb(WandbLoggerCallback):
    """W&B's callback with the trial's group as its run group (``<job>/<group>``)."""

    def __init__(self, group_of: Callable[[Any], str], *, job_name: str, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.group_of, self.job_name = group_of, job_name

    def log_trial_start(self, trial: Any) -> None:
        self.group = f"{self.job_name}/{self.group_of(trial)}"
        super().log_trial_start(trial)
