"""Tune as Algorithm 1's executor: the whole tree is one Tune experiment whose trials are its
nodes (one CPU each, as many at once as the cluster has CPUs; Tune runs are never nested in
trials).

Two thin adapters connect Tune to the tree they are given (:class:`Algorithm1`, with any
side work beside it: :mod:`ctxtree.tree.side_work`): a Searcher
that proposes what ``tree.next()`` offers as trials (in a generator that a resume never takes
for finished), and a Callback that tells the tree which trials are live and hands each ended
one back. The experiment runs through ``tune.run``, which
takes the adapters afresh on every invocation, also when it resumes a killed experiment from
its saved state (interrupted trials resume from their checkpoints): nothing of the tree is
pickled into the experiment, and no global connects them.
"""

from __future__ import annotations

import contextlib
import os
import time
from typing import Any

import ray
from ray import tune
from ray.tune import Callback, ResumeConfig
from ray.tune.experiment import Trial
from ray.tune.search import ConcurrencyLimiter, Searcher, SearchGenerator

from ctxtree import console
from ctxtree.config import JobConfig
from ctxtree.envs.contexts import ContextSet
from ctxtree.interrupts import tune_running
from ctxtree.run_dir import RunDir
from ctxtree.tree.algorithm1 import Algorithm1, SideWork, TrialOutcome
from ctxtree.tree.live_view import LiveView
from ctxtree.tree.progress import log
from ctxtree.tree.side_work import TrialSource, routed_plans, trial_source
from ctxtree.tree.store import TreeStore
from ctxtree.tree.tracking import trial_groups
from ctxtree.tree.trial import StoredPlans, trial_trainable
from ctxtree.tree.tune_logs import storage_noise_muted
from ctxtree.tree.tuners import KEEP_CHECKPOINTS, trial_callbacks

EXPERIMENT = "tree"
"""The tree's Tune experiment, under ``<run_dir>/tune``."""


class NodeSearcher(Searcher):
    """Proposes ``{"node_id": ..., "proposed_at": ...}`` for what the tree (and its side
    work) offers (``proposed_at``: when, so that a trial can report how long it waited)."""

    def __init__(self, tree: TrialSource) -> None:
        super().__init__()
        self.tree = tree

    def set_search_properties(self, metric: str | None, mode: str | None, config: dict, **spec):
        return True

    def suggest(self, trial_id: str) -> dict | None:
        offer = self.tree.next()
        if offer.finished:
            return Searcher.FINISHED  # type: ignore[return-value]  # Tune's own sentinel, a str
        if offer.node_id is None:
            return None
        return {"node_id": offer.node_id, "proposed_at": time.time()}

    def on_trial_complete(self, trial_id: str, result: dict | None = None, error: bool = False):
        """The Callback records trials (it sees their checkpoints); nothing to learn here."""

    def save_to_dir(self, checkpoint_dir: str, session_str: str = "default") -> None:
        """The tree's state is its store; this searcher has nothing of its own to save."""

    def restore_from_dir(self, checkpoint_dir: str) -> None:
        """See :meth:`save_to_dir`: a resumed experiment reads the tree from the store."""


class TreeSearch(SearchGenerator):
    """Tune's generator of the searcher's trials, except that a resumed experiment is never
    finished by its saved state: Tune saves "finished" with the experiment, so a run stopped
    after the searcher's last word (a full disk, a signal) would resume with nothing left to
    ask for; the tree, read from the store, is what says whether it is finished."""

    def set_state(self, state: dict) -> None:
        super().set_state({**state, "finished": False})


class GrowthCallback(Callback):
    """Tells the tree which trials are live before Tune asks for more, and hands each ended
    trial back."""

    def __init__(self, tree: TrialSource) -> None:
        self.tree = tree

    def on_step_begin(self, iteration: int, trials: list, **info: Any) -> None:
        self.tree.running(
            {
                str(t.config["node_id"])
                for t in trials
                if "node_id" in t.config and t.status not in (Trial.TERMINATED, Trial.ERROR)
            }
        )

    def on_trial_complete(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
        self.tree.trained(outcome_of(trial, failed=False))

    def on_trial_error(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
        self.tree.trained(outcome_of(trial, failed=True))


class TuneExecutor:
    """Trains the tree's nodes as the trials of one Tune experiment, resumed after a kill."""

    def __init__(self, *, job: JobConfig, store: TreeStore, contexts: ContextSet) -> None:
        self.job, self.store, self.contexts = job, store, contexts

    def run(self, tree: Algorithm1, side: SideWork | None = None) -> None:
        """Run the experiment until the tree (and ``side``) is finished (or Tune stops: a
        signal)."""
        experiment = f"{self.store.run.tune_storage()}/{EXPERIMENT}"
        resume = resumable(experiment)
        if resume:
            log(f"restoring the tree's trials from {experiment}")
        source = trial_source(tree, side)
        view = LiveView(tree) if LiveView.wanted() else None  # on a terminal
        callbacks = trial_callbacks(
            self.job,
            self.store,
            groups=trial_groups(
                self.store.uri,
                side_uri=None if side is None else side.run_dir,
                side_ids=frozenset() if side is None else side.trial_ids,
            ),
            extra=(GrowthCallback(source), *([view] if view else [])),
            progress_lines=view is None,
        )
        trainable = trial_trainable(
            job=self.job,
            contexts=self.contexts,
            plans=routed_plans(StoredPlans(job=self.job, run_dir=self.store.run.location), side),
        )
        shown = console.live(view.lines) if view else contextlib.nullcontext()
        with tune_running(), storage_noise_muted(), shown:
            tune.run(
                trainable,
                name=EXPERIMENT,
                storage_path=self.store.run.tune_storage(),
                verbose=0,
                callbacks=callbacks,
                max_failures=self.job.tree.max_failures,
                checkpoint_config=tune.CheckpointConfig(num_to_keep=KEEP_CHECKPOINTS),
                search_alg=tree_search(source),
                num_samples=-1,
                # a node's trial runs in the process of an ended one (no process start per
                # node: bench/tree_wall.py measured 1.36x -> 1.06x the lower bound)
                reuse_actors=True,
                raise_on_failed_trial=False,
                # errored trials stay errored: their nodes are stored as failed
                resume_config=ResumeConfig() if resume else None,
            )


def tree_search(tree: TrialSource) -> TreeSearch:
    """The tree's searcher, as many trials at once as the cluster has CPUs (nodes proposed
    together start together)."""
    cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
    return TreeSearch(ConcurrencyLimiter(NodeSearcher(tree), max_concurrent=cpus))


def resumable(experiment: str) -> bool:
    """Whether Tune saved the state of ``experiment`` (a path or URI): its trials resume.

    An experiment killed before its first save has none and starts afresh (its nodes are in
    the store, so nothing is lost).
    """
    return any(n.startswith("experiment_state-") for n in RunDir(experiment).entries())


def outcome_of(trial: Trial, *, failed: bool) -> TrialOutcome:
    """An ended trial as the tree records it."""
    return TrialOutcome(
        node_id=str(trial.config.get("node_id")),
        checkpoint=trial.checkpoint,
        metrics=trial.last_result or {},
        error=_trial_error(trial) if failed else None,
    )


def _trial_error(trial: Trial) -> str:
    """A failed trial's error: Tune's error file, on the driver (it reaches the run's storage
    only at Tune's next sync) or else in storage; its own failure to read (a file truncated
    by a full disk) is the error then."""
    local = trial.error_file
    try:
        if local is not None and os.path.exists(local):
            with open(local) as src:
                return src.read()
        return str(trial.get_error() or f"trial {trial.trial_id} failed (no error file)")
    except Exception as err:
        return f"trial {trial.trial_id} failed; its error could not be read ({err!r})"
