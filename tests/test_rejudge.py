"""scripts/rejudge.py: a stored tree's splits judged again from its checkpoints, no training."""

from __future__ import annotations

import sys
from dataclasses import replace

import pandas as pd
import pytest
import yaml

from ctxtree.experiments.runner import run_experiment
from ctxtree.job import parse_job
from ctxtree.run_dir import RunDir
from ctxtree.tree.composite import CompositePolicy
from ctxtree.tree.driver import run_job
from ctxtree.tree.store import TreeStore
from ctxtree.tree.verdict import AlternativeChoice, SplitJudgement

from conftest import JOBS, ROOT

sys.path.insert(0, str(ROOT / "scripts"))
import rejudge

MATCHED = {"max_depth": 1, "judge_against": "continued", "undo": "partial"}


def test_a_replay_under_the_same_alternative_gives_the_stored_verdict(ray_local, tmp_path):
    """The toy judged against its continuation: replayed with ``continued`` the verdict is
    the stored one to the digit (same episodes, same checkpoints); with ``best`` the parent
    as it stands is a candidate too and the choice is recorded."""
    data = yaml.safe_load((JOBS / "demo-toy.yaml").read_text())
    data["tree"] = MATCHED
    run_dir = tmp_path / "toy"
    run_job(parse_job(data), str(run_dir))
    root = TreeStore(str(run_dir)).read_tree().nodes["0"]
    assert rejudge.tree_dirs(run_dir) == [run_dir]
    (same,) = rejudge.rejudge_tree(run_dir, "continued").splits
    assert same.node_id == "0" and same.was_against == same.now_against == "0.c"
    assert same.verdict.reason == root.verdict_reason
    assert same.was == root.split_verdict.value
    assert same.verdict.net_gain.mean_difference == root.net_gain
    best = rejudge.rejudge_tree(run_dir, "best")
    (split,) = best.splits
    assert split.now_against in ("0", "0.c")
    assert "the parent as it stands" in split.verdict.reason
    assert best.state.nodes["0"].judged_against == split.now_against


@pytest.fixture(scope="module")
def toy_experiment(ray_local, tmp_path_factory):
    """The Figure 2 toy compared with its fair F1 base, the tree judged against its
    continuation (one seed, small episode sets)."""
    data = yaml.safe_load((JOBS / "toy-comparison.yaml").read_text())
    data["tree"] = {**MATCHED, "prune": True}
    data["experiment"] = {
        "seeds": [0],
        "methods": ["algo1", "base_fair"],
        "baseline_architecture": ["f1"],
        "episodes": 60,
        "n_mc": 20,
    }
    run_dir = tmp_path_factory.mktemp("rejudge") / "run"
    assert run_experiment(parse_job(data), str(run_dir)).ok
    return run_dir


def _tables(run_dir, name: str) -> pd.DataFrame:
    table = pd.read_parquet(run_dir / "cells" / "ppo-seed0" / f"{name}.parquet")
    return table.drop(columns=["wall_s"], errors="ignore")


def test_an_experiment_replayed_under_its_own_alternative_is_the_stored_one(
    toy_experiment, tmp_path
):
    """Stored again under the judgement it ran with, every table of the cell is the stored
    one, Algorithm 1's episodes played again included (same routes, same returns)."""
    out = tmp_path / "continued"
    (record,) = rejudge.write_experiment(toy_experiment, out, "continued")
    assert record.tree == "ppo-seed0" and record.was_against == record.now_against
    for name in ("episodes", "clusters", "methods"):
        stored, again = _tables(toy_experiment, name), _tables(out, name)
        key = [c for c in stored.columns if c != "return"]
        pd.testing.assert_frame_equal(
            stored.sort_values(key).reset_index(drop=True),
            again.sort_values(key).reset_index(drop=True),
        )


def test_under_best_contexts_given_back_play_the_chosen_alternative(toy_experiment, tmp_path):
    """Judged against the continuation or the parent as it stands (``best``), the new
    run records ``best``; every leaf that acts with another node acts with the chosen
    alternative, and the fair base's rows are the stored ones."""
    out = tmp_path / "best"
    (record,) = rejudge.write_experiment(toy_experiment, out, "best")
    assert RunDir(str(out)).read_job().tree.judge_against == "best"
    tree_dir = out / "cells" / "ppo-seed0" / "algo1"
    chosen = TreeStore(str(tree_dir)).read_tree().nodes[record.now_against]
    composite = CompositePolicy.load(tree_dir)
    acting = {n.node_id: n.acts_with for n in composite.nodes.values()}
    undone = set(record.verdict.undone) if record.verdict.pays else {"0"}
    for leaf in composite.acting:
        actor = chosen if leaf in undone else composite.nodes[leaf]
        assert composite.acting[leaf] == actor.trained_checkpoint(), leaf
        assert acting[leaf] == (None if actor.node_id == leaf else chosen.node_id)
    fair = _tables(toy_experiment, "episodes").query("method == 'base_fair-f1'")
    again = _tables(out, "episodes").query("method == 'base_fair-f1'")
    pd.testing.assert_frame_equal(fair.reset_index(drop=True), again.reset_index(drop=True))


def test_a_verdict_that_keeps_a_child_the_run_undid_is_refused(toy_experiment):
    """A child undone in the run never had its own split proposed, so a verdict keeping it
    cannot be replayed: refused, naming the split and the child."""
    tree_dir = toy_experiment / "cells" / "ppo-seed0" / "algo1"
    job = RunDir(str(tree_dir)).read_job()
    state = TreeStore(str(tree_dir)).read_tree()
    (split,) = rejudge.rejudge_tree(tree_dir, "continued").splits
    kids = [n.node_id for n in rejudge.cluster_children(state, "0")]
    state.nodes[kids[0]].acts_with = "0.c"  # as a partial undo leaves it
    keeps_all = replace(split.verdict, kept=tuple(kids), undone=())
    judged = SplitJudgement(AlternativeChoice("0.c", None), {}, keeps_all)
    with pytest.raises(rejudge.NotReplayable, match=f"node 0: child\\(ren\\) {kids[0]}"):
        rejudge.replay_verdict(job, state, state.nodes["0"], judged)
