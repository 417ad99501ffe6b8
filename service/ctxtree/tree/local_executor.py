"""One process as Algorithm 1's executor: the same loop as Tune's experiment, the nodes trained
one after another in the driver's process, without Tune (tests, debugging, a notebook).

Each node's trial is :func:`ctxtree.tree.trial.train_node` with an in-process session: its
checkpoints are copied to ``<run_dir>/local/<node_id>/`` and its last report is the outcome.
Judgements still run as Ray tasks, as in a Tune run. Local run directories only; an
interrupted node trains again from the start of its stage on the next run.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path
from typing import Any

from ray.train import Checkpoint

from ctxtree.config import ConfigError, JobConfig
from ctxtree.envs.contexts import ContextSet
from ctxtree.tree.algorithm1 import Algorithm1, SideWork, TrialOutcome
from ctxtree.tree.side_work import routed_plans, trial_source
from ctxtree.tree.store import TreeStore
from ctxtree.tree.trial import PlanSource, StoredPlans, train_node

POLL_S = 0.1
"""How often the loop looks again while only a judgement is running."""


class LocalSession:
    """A trial's session in this process: checkpoints copied under ``directory``."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        self.metrics: dict[str, Any] = {}
        self.last: Checkpoint | None = None

    def checkpoint(self) -> Checkpoint | None:
        return None  # nothing interrupted to resume from within one process

    def report(self, metrics: dict[str, Any], checkpoint: Checkpoint | None) -> None:
        self.metrics = metrics
        if checkpoint is not None:
            dest = self.directory / f"checkpoint_{int(metrics['iteration']):06d}"
            shutil.copytree(checkpoint.path, dest, dirs_exist_ok=True)
            self.last = Checkpoint.from_directory(str(dest))


class InProcessExecutor:
    """Trains the tree's nodes one at a time in this process."""

    def __init__(self, *, job: JobConfig, store: TreeStore, contexts: ContextSet) -> None:
        if "://" in store.run.location:
            raise ConfigError(
                "--run-dir", store.uri, "the in-process executor needs a local directory"
            )
        self.job, self.store, self.contexts = job, store, contexts

    def run(self, tree: Algorithm1, side: SideWork | None = None) -> None:
        """Train what the tree (and ``side``) offers, one node at a time, until it is
        finished."""
        source = trial_source(tree, side)
        plans = routed_plans(StoredPlans(job=self.job, run_dir=self.store.run.location), side)
        while True:
            offer = source.next()
            if offer.finished:
                return
            if offer.node_id is None:
                time.sleep(POLL_S)  # a judgement is running
                continue
            source.trained(self._train(offer.node_id, plans))

    def _train(self, node_id: str, plans: PlanSource) -> TrialOutcome:
        session = LocalSession(Path(self.store.run.location) / "local" / node_id)
        error = None
        try:
            train_node(
                {"node_id": node_id},
                job=self.job,
                contexts=self.contexts,
                plans=plans,
                session=session,
            )
        except Exception as err:  # the node fails, as a Tune trial out of retries does
            error = f"{type(err).__name__}: {err}"
        return TrialOutcome(node_id, session.last, session.metrics, error)
