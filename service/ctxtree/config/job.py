"""The whole job: one section per concern, and the hash that binds a run directory to it."""

from __future__ import annotations

import hashlib
import json

from pydantic import Field

from ctxtree.config.base import StrictSection
from ctxtree.config.contexts import ContextsConfig
from ctxtree.config.env import EnvConfig
from ctxtree.config.experiment import ExperimentConfig
from ctxtree.config.tracking import TrackingConfig
from ctxtree.config.training import TrainingConfig
from ctxtree.config.tree import ClusteringConfig, TreeConfig


class JobConfig(StrictSection):
    """A whole ctxtree job (the YAML file)."""

    name: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")
    """Job name: up to 64 letters, digits and ``_.-``, not starting with ``.`` (so never
    ``.`` or ``..``); used in run directories and reports."""
    description: str = Field(default="", max_length=10_000)
    """Free text shown by ``ctxtree validate``."""
    env: EnvConfig
    """The env family."""
    contexts: ContextsConfig
    """The context set."""
    training: TrainingConfig = TrainingConfig()
    """Algorithm and hyperparameters of every policy the job trains."""
    clustering: ClusteringConfig = ClusteringConfig()
    """How context embeddings are clustered."""
    tree: TreeConfig = TreeConfig()
    """Algorithm 1's tree: split rule, depth, sizes, budgets."""
    experiment: ExperimentConfig | None = None
    """A comparison of methods; when present, ``ctxtree run`` runs it instead of the tree
    alone."""
    tracking: TrackingConfig | None = None
    """Log every trial to MLflow or W&B as well (None: TensorBoard files only)."""

    def config_hash(self) -> str:
        """Stable hash of the validated config, stored with runs to refuse a changed job."""
        blob = json.dumps(self.model_dump(mode="json", exclude_none=True), sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]
