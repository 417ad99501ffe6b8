"""A split probed early (tree.probe_at): one with nothing to gain is undone at the probe and
its children's unspent budget goes to the continuation; one ahead there trains on and is
judged in full."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pytest
import yaml

from ctxtree.config import JobConfig
from ctxtree.experiments.prune_text import prune_summary
from ctxtree.job import parse_job
from ctxtree.summary import job_summary
from ctxtree.tree.driver import RunOutcome, run_job
from ctxtree.tree.node import NodeRecord, NodeRole, NodeStatus, Verdict
from ctxtree.tree.prune import Judgement, finish_judgement
from ctxtree.tree.schedule import next_work
from ctxtree.tree.store import TreeState, TreeStore
from ctxtree.tree.verdict import ChildRuns

from conftest import JOBS

BUDGET = 8000  # the demo toy's env steps per node


def _toy(**tree):
    data = yaml.safe_load((JOBS / "demo-toy.yaml").read_text())
    data["tree"] = {"max_depth": 1, **tree}
    return parse_job(data)


def _probed_split() -> TreeState:
    """A root split in two, its children and its continuation trained for a quarter of the
    children's budget (the probe's share)."""
    root = NodeRecord("0", None, 0, "ppo", status=NodeStatus.DONE, n_contexts=40)
    root.members, root.split, root.env_steps = list(range(40)), True, BUDGET
    kids = [
        NodeRecord(f"0.{j}", "0", 1, "ppo", status=NodeStatus.DONE, n_contexts=20) for j in range(2)
    ]
    for j, kid in enumerate(kids):
        kid.members = list(range(20 * j, 20 * j + 20))
        kid.env_steps = kid.target_steps = BUDGET // 4
        kid.checkpoint = f"/ckpt/0.{j}"
    cont = NodeRecord("0.c", "0", 1, "ppo", status=NodeStatus.DONE, n_contexts=40)
    cont.role, cont.members, cont.split = NodeRole.CONTINUATION, root.members, False
    cont.env_steps = cont.target_steps = BUDGET // 2
    return TreeState(nodes={n.node_id: n for n in (root, *kids, cont)})


def _judgement(ray, shift: float) -> Judgement:
    """Each child's returns ``shift`` above its continuation's, episode by episode (with
    noise), and the parent as it stands far behind."""
    rng = np.random.default_rng(0)
    refs = {}
    for kid in ("0.0", "0.1"):
        continued = rng.normal(0.0, 1.0, 100)
        runs = ChildRuns(
            child=continued + shift + rng.normal(0.0, 0.1, 100),
            alternatives={"0": continued - 5.0, "0.c": continued},
            seed=1,
        )
        refs[kid] = ray.put(runs)
    return Judgement("0", refs)


def test_a_split_ahead_at_its_probe_trains_on_and_is_judged_in_full(ray_local):
    job = _toy(init="continue", probe_at=0.25)
    state = _probed_split()
    root, cont = state.nodes["0"], state.nodes["0.c"]
    kids = [state.nodes["0.0"], state.nodes["0.1"]]
    outcome = finish_judgement(job, state, _judgement(ray_local, +1.0))
    assert outcome.startswith("probe passed")
    assert root.probe_gain == pytest.approx(1.0, abs=0.1)
    assert root.split is True and root.split_verdict is None  # not judged yet
    for kid in kids:
        assert kid.status == NodeStatus.PENDING and kid.target_steps is None  # its full budget
        assert kid.vs_parent is None and kid.judged_steps is None
    assert cont.status == NodeStatus.PENDING and cont.target_steps == 2 * BUDGET
    assert {n.node_id for n in next_work(state, prune=True).train} == {"0.0", "0.1", "0.c"}
    for node, steps in ((kids[0], BUDGET), (kids[1], BUDGET), (cont, 2 * BUDGET)):
        node.move_to(NodeStatus.DONE)
        node.env_steps = steps
    assert next_work(state, prune=True).judge == [root]  # judged again, in full
    outcome = finish_judgement(job, state, _judgement(ray_local, +1.0))
    assert outcome.startswith("split kept")
    assert root.split_verdict == Verdict.KEPT and "at the probe" not in root.verdict_reason
    assert all(k.judged_steps == BUDGET and k.status == NodeStatus.DONE for k in kids)
    assert cont.status == NodeStatus.DONE and cont.env_steps == 2 * BUDGET  # nothing unspent
    assert "(after its probe, passed at +0.996)" in prune_summary(state)


def test_a_split_behind_at_its_probe_is_undone_there_and_gives_its_budget_back(ray_local):
    job = _toy(init="continue", probe_at=0.25)
    state = _probed_split()
    root, cont = state.nodes["0"], state.nodes["0.c"]
    outcome = finish_judgement(job, state, _judgement(ray_local, -1.0))
    assert outcome.startswith("split undone at the probe (0.25 of the children's budget)")
    assert root.split is False and root.split_verdict == Verdict.UNDONE
    assert root.verdict_reason.startswith("at the probe") and root.probe_gain < 0
    assert root.acts_with == "0.c"
    for kid in (state.nodes["0.0"], state.nodes["0.1"]):
        assert kid.status == NodeStatus.PRUNED and kid.judged_steps == BUDGET // 4
    # the continuation trains on with the children's unspent 2 x 6000 env steps
    assert cont.status == NodeStatus.PENDING and cont.target_steps == 2 * (BUDGET - BUDGET // 4)
    assert "(at the probe)" in prune_summary(state)


class _TreeRun(NamedTuple):
    """A real tree run on the toy: its outcome, tree, root, continued root and children."""

    outcome: RunOutcome
    state: TreeState
    root: NodeRecord
    cont: NodeRecord
    kids: list[NodeRecord]


def _run_tree(job: JobConfig, run_dir: str) -> _TreeRun:
    outcome = run_job(job, run_dir)
    state = TreeStore(run_dir).read_tree()
    kids = [n for n in state.nodes.values() if n.parent_id == "0" and n.role == NodeRole.CLUSTER]
    return _TreeRun(outcome, state, state.nodes["0"], state.nodes["0.c"], kids)


def test_scratch_children_far_behind_at_the_probe_stop_there(ray_local, tmp_path):
    """The toy (no split can pay), the paper's scratch children probed at a quarter of their
    budget: the split is proposed, undone at the probe, and the continued parent trains what
    the children did not spend."""
    job = _toy(init="scratch", probe_at=0.25)
    assert "(probed at 0.25)" in job_summary(job)
    outcome, _, root, cont, kids = _run_tree(job, str(tmp_path / "probe"))
    assert root.k == 2 and len(kids) == 2  # a split was proposed ...
    assert root.split is False and root.split_verdict == Verdict.UNDONE  # ... and undone
    assert root.verdict_reason.startswith("at the probe") and root.probe_gain <= 0
    spent = sum(k.env_steps for k in kids)
    for kid in kids:
        assert kid.status == NodeStatus.PRUNED and kid.env_steps < BUDGET / 2
    assert cont.env_steps >= 2 * BUDGET - spent  # the children's unspent steps
    assert outcome.env_steps == root.env_steps + spent + cont.env_steps


def test_the_default_tree_continues_the_parent_and_undoes_a_split_with_nothing_to_gain(
    ray_local, tmp_path
):
    """The default tree (children start as the root continued, probed at a quarter of their
    budget) on the toy, where no split can pay: the split is proposed and undone, at its
    probe or in full, the continued root serves every context, and every env step trained
    is counted once."""
    job = _toy()
    assert (job.tree.init, job.tree.probe_at) == ("continue", 0.25)
    assert "(probed at 0.25)" in job_summary(job)
    assert "children start as the parent continued" in job_summary(job)
    outcome, state, root, cont, kids = _run_tree(job, str(tmp_path / "default"))
    assert root.k == 2 and len(kids) == 2 and root.probe_gain is not None
    assert root.split is False and root.split_verdict == Verdict.UNDONE
    assert all(k.status == NodeStatus.PRUNED for k in kids)
    assert [n.node_id for n in state.leaves()] == ["0"] and outcome.leaves == 1
    assert outcome.env_steps == root.env_steps + cont.env_steps + sum(k.env_steps for k in kids)
    if root.verdict_reason.startswith("at the probe"):  # the rest went to the continuation
        assert all(k.env_steps < BUDGET / 2 for k in kids)
        assert cont.env_steps >= 2 * BUDGET - sum(k.env_steps for k in kids)
