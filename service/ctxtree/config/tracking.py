"""The ``tracking`` section: Tune's experiment-tracker callbacks (MLflow or W&B), by one key.

Every trial (each tree node, each baseline policy) is then logged as one tracker run with
its config (the node id) and its training metrics, beside Tune's TensorBoard files.
"""

from __future__ import annotations

import importlib.util
from typing import Literal

from pydantic import Field

from ctxtree.config.base import StrictSection

Logger = Literal["mlflow", "wandb"]
PACKAGES: dict[str, str] = {"mlflow": "mlflow", "wandb": "wandb"}
"""The Python package each logger needs (installed separately: ``pip install mlflow``)."""


class TrackingConfig(StrictSection):
    """Log every trial to an experiment tracker through Tune's logger callback.

    Where a run logs, not what it trains: not part of a run's config hash, so a run resumes
    with another tracker or none."""

    logger: Logger
    """mlflow (Tune's ``MLflowLoggerCallback``) or wandb (``WandbLoggerCallback``); the
    package must be installed."""
    uri: str | None = Field(default=None, min_length=1, max_length=2048)
    """MLflow tracking URI (``http://...``, ``sqlite:///...``); None: MLflow's own default
    (``MLFLOW_TRACKING_URI``, else ``./mlruns``). Not used by wandb (it reads
    ``WANDB_API_KEY``, ``WANDB_MODE`` ...)."""
    project: str | None = Field(default=None, min_length=1, max_length=128)
    """MLflow experiment or W&B project name; None: the job's name."""


def missing_package(cfg: TrackingConfig) -> str | None:
    """The logger's package when it is not installed, else None."""
    package = PACKAGES[cfg.logger]
    return None if importlib.util.find_spec(package) is not None else package
