"""Algorithm 1's loop over its two executors: the same tree in one process as in Tune's
experiment, and the loop's steps on a tree that needs no training."""

from __future__ import annotations

import numpy as np
import pytest

from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import parse_job
from ctxtree.tree.algorithm1 import Algorithm1, Next, grow
from ctxtree.tree.driver import _new_tree, run_job
from ctxtree.tree.local_executor import InProcessExecutor
from ctxtree.tree.node import NodeStatus
from ctxtree.tree.store import TreeStore

from conftest import toy_job_data


def _shape(run_dir: str) -> dict[str, tuple]:
    """Each node's status, split, K and members: what makes two trees the same tree."""
    nodes = TreeStore(run_dir).read_tree().nodes
    return {
        n.node_id: (str(n.status), n.split, n.k, tuple(sorted(n.members)), n.acts_with)
        for n in nodes.values()
    }


@pytest.mark.parametrize(
    "tree",
    [
        {"max_depth": 2, "prune": False},
        # judged early against the continued parent: judgements, a continuation, undo
        pytest.param(
            {"max_depth": 1, "judge_against": "continued", "judge_at": 0.5, "undo": "partial"},
            marks=pytest.mark.slow,
        ),
    ],
    ids=["no-prune", "earned"],
)
def test_one_process_grows_the_same_tree_as_tunes_experiment(ray_local, tmp_path, tree):
    data = toy_job_data(env_steps=4000)
    data["tree"] = tree
    job = parse_job(data)
    via_tune = run_job(job, str(tmp_path / "tune"))
    in_process = run_job(job, str(tmp_path / "local"), executor=InProcessExecutor)
    assert via_tune.ok and in_process.ok
    tune_tree, local_tree = _shape(str(tmp_path / "tune")), _shape(str(tmp_path / "local"))
    assert local_tree == tune_tree
    assert len(tune_tree) >= 3  # the root split: the comparison is of a tree, not of a root
    assert in_process.env_steps == via_tune.env_steps
    assert (tmp_path / "local" / "local" / "0").is_dir()  # its checkpoints, in the run
    assert not (tmp_path / "local" / "tune" / "tree").exists()  # and no Tune experiment


class _Recorder:
    """An executor that only records that it was asked to run."""

    def __init__(self) -> None:
        self.ran = False

    def run(self, tree: Algorithm1) -> None:
        self.ran = True


def test_a_finished_tree_asks_its_executor_for_nothing(tmp_path):
    job = parse_job(toy_job_data())
    contexts = sample_contexts(job.contexts)
    state = _new_tree(job, contexts)
    root = state.nodes["0"]
    root.status, root.split = NodeStatus.FAILED, False
    tree = Algorithm1(job=job, store=TreeStore(str(tmp_path)), contexts=contexts, state=state)
    executor = _Recorder()
    grow(tree, executor)
    assert tree.finished() and not executor.ran
    assert tree.next() == Next(None, finished=True)


def test_the_loop_offers_the_largest_pending_node_first_and_waits_for_live_ones(tmp_path):
    job = parse_job(toy_job_data())
    contexts = sample_contexts(job.contexts)
    state = _new_tree(job, contexts)
    tree = Algorithm1(job=job, store=TreeStore(str(tmp_path)), contexts=contexts, state=state)
    assert tree.next() == Next("0")
    assert tree.next() == Next(None, finished=False)  # the root is training
    tree.running(set())  # the executor lost it (say, a restart): offered again
    assert tree.next() == Next("0")
    assert np.array_equal(sorted(state.nodes["0"].members), np.arange(40))
