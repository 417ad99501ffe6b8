"""scripts/rejudge.py: a stored tree's splits judged again from its checkpoints, no training."""

from __future__ import annotations

import sys

import yaml

from ctxtree.job import parse_job
from ctxtree.tree.driver import run_job
from ctxtree.tree.store import TreeStore

from conftest import JOBS, ROOT

sys.path.insert(0, str(ROOT / "scripts"))
import rejudge


def test_a_replay_under_the_same_alternative_gives_the_stored_verdict(ray_local, tmp_path):
    """The toy judged against its continuation: replayed with ``continued`` the verdict is
    the stored one to the digit (same episodes, same checkpoints); with ``best`` the parent
    as it stands is a candidate too and the choice is recorded."""
    data = yaml.safe_load((JOBS / "demo-toy.yaml").read_text())
    data["tree"] = {"max_depth": 1, "judge_against": "continued", "undo": "partial"}
    run_dir = tmp_path / "toy"
    run_job(parse_job(data), str(run_dir))
    root = TreeStore(str(run_dir)).read_tree().nodes["0"]
    assert rejudge.tree_dirs(run_dir) == [run_dir]
    (same,) = rejudge.rejudge_tree(run_dir, "continued")
    assert same.node_id == "0" and same.was_against == same.now_against == "0.c"
    assert same.verdict.reason == root.verdict_reason
    assert same.was == root.split_verdict.value
    assert same.verdict.net_gain.mean_difference == root.net_gain
    (best,) = rejudge.rejudge_tree(run_dir, "best")
    assert best.now_against in ("0", "0.c")
    assert "the better of the parent as it stands" in best.verdict.reason
