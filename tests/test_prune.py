"""A split must pay (tree.prune): splits whose children are no better than their parent are
undone, useful ones kept, and a context set without structure leaves the root a leaf."""

from __future__ import annotations

import numpy as np
import yaml

from ctxtree.config import JobConfig
from ctxtree.job import load_job, parse_job
from ctxtree.statistics import PairedComparison
from ctxtree.tree.composite import CompositePolicy
from ctxtree.tree.driver import run_job
from ctxtree.tree.prune import beats_parent, net_gain, split_pays
from ctxtree.tree.store import NodeRecord, NodeStatus, TreeStore
from ctxtree.tree.view import render_tree

from conftest import JOBS


def test_a_child_beats_its_parent_only_when_better_and_significant():
    def cmp(diff: float, p: float) -> PairedComparison:
        return PairedComparison(diff, p, diff - 1, diff + 1)

    assert beats_parent(cmp(0.5, 0.01), 0.05)
    assert not beats_parent(cmp(0.5, 0.2), 0.05)
    assert not beats_parent(cmp(-0.5, 0.001), 0.05)  # significantly worse is not better


def test_a_split_pays_only_when_a_child_beats_the_parent_and_the_children_gain_in_total():
    """Cases seen in the converged rerun (child - parent, contexts, p)."""

    def split(*children: tuple[float, int, float]) -> bool:
        kids = [
            NodeRecord(f"0.{i}", "0", 1, "a2c", n_contexts=n, vs_parent=d)
            for i, (d, n, _) in enumerate(children)
        ]
        results = {
            k.node_id: PairedComparison(d, p, d - 1, d + 1)
            for k, (d, _, p) in zip(kids, children, strict=True)
        }
        return split_pays(kids, results, 0.05)

    assert split((77.3, 100, 1e-33), (155.0, 100, 1e-13))  # both better
    assert split((-104.8, 100, 1e-4), (138.7, 100, 1e-4))  # one worse, a net gain: kept
    assert not split((1.31, 50, 0.001), (-0.01, 100, 0.3), (-363.9, 50, 1e-4))  # net -90.7
    assert not split((7.58, 100, 0.02), (-51.0, 100, 0.10))  # net -21.7
    assert not split((5.0, 100, 0.2), (3.0, 100, 0.3))  # a gain, but no child significant
    kids = [
        NodeRecord("0.0", "0", 1, "ppo", n_contexts=50, vs_parent=4.0),
        NodeRecord("0.1", "0", 1, "ppo", n_contexts=150, vs_parent=-1.0),
    ]
    assert net_gain(kids) == (50 * 4.0 - 150 * 1.0) / 200


def _toy(**tree) -> JobConfig:
    """The demo toy (8k env steps per node): its best action does not depend on the context."""
    data = yaml.safe_load((JOBS / "demo-toy.yaml").read_text())
    data["tree"] = {"max_depth": 1, **tree}
    return parse_job(data)


def _sign_toy() -> JobConfig:
    """The toy with c2 = -1 or +1: the best action flips with the context (a split pays)."""
    data = yaml.safe_load((JOBS / "demo-toy.yaml").read_text())
    c2 = {
        "name": "c2",
        "kind": "effective",
        "ranges": [
            {"ids": [0, 19], "dist": "normal", "mean": -1.0, "std": 0.05},
            {"ids": [20, 39], "dist": "normal", "mean": 1.0, "std": 0.05},
        ],
    }
    data["contexts"].update(
        features=[c2],
        groups=[{"ids": [0, 19], "label": "neg"}, {"ids": [20, 39], "label": "pos"}],
    )
    data["training"]["env_steps"] = 4000
    data["tree"] = {"max_depth": 1}
    return parse_job(data)


def test_a_split_that_does_not_pay_is_undone_and_the_composite_routes_to_the_parent(
    ray_local, tmp_path
):
    run_dir = str(tmp_path / "toy")
    outcome = run_job(_toy(), run_dir)
    state = TreeStore(run_dir).read_tree()
    root, kids = state.nodes["0"], [state.nodes["0.0"], state.nodes["0.1"]]
    assert root.split is False and root.split_reason.startswith("split undone")
    assert "root is always a candidate" in root.split_reason  # the original decision is kept
    assert root.k == 2  # the partition it had stays recorded
    for kid in kids:
        assert kid.status == NodeStatus.PRUNED and kid.checkpoint is not None
        assert kid.vs_parent_p is not None and kid.vs_parent_low <= kid.vs_parent_high
        assert not (kid.vs_parent > 0 and kid.vs_parent_p < 0.05)
    assert [n.node_id for n in state.leaves()] == ["0"]
    assert outcome.leaves == 1 and outcome.env_steps == sum(n.env_steps for n in [root, *kids])
    composite = CompositePolicy.load(run_dir)
    contexts = TreeStore(run_dir).read_contexts()
    assert set(composite.router.route_set(contexts).tolist()) == {"0"}
    text = render_tree(run_dir)
    assert "pruned" in text and "2 pruned" in text
    # a rerun finds nothing to do and keeps the pruned split
    again = run_job(_toy(), run_dir)
    assert again.leaves == 1
    assert TreeStore(run_dir).read_tree().nodes["0.0"].status == NodeStatus.PRUNED


def test_prune_off_keeps_the_same_split(ray_local, tmp_path):
    run_dir = str(tmp_path / "toy")
    run_job(_toy(prune=False), run_dir)
    state = TreeStore(run_dir).read_tree()
    assert state.nodes["0"].split and len(state.leaves()) == 2
    assert all(n.vs_parent is None for n in state.nodes.values())  # nothing was judged


def test_a_split_that_pays_is_kept(ray_local, tmp_path):
    run_dir = str(tmp_path / "sign")
    run_job(_sign_toy(), run_dir)
    state = TreeStore(run_dir).read_tree()
    assert state.nodes["0"].split is True
    kids = [state.nodes["0.0"], state.nodes["0.1"]]
    assert all(k.status == NodeStatus.DONE for k in kids)
    assert any(k.vs_parent > 0 and k.vs_parent_p < 0.05 for k in kids)
    routes = CompositePolicy.load(run_dir).router.route_set(TreeStore(run_dir).read_contexts())
    assert set(routes.tolist()) == {"0.0", "0.1"}


def test_no_structure_leaves_the_root_a_leaf(ray_local, tmp_path):
    """At the job's own budget (100k env steps per node): the structure rule splits the g
    continuum (silhouette about 0.65), and the split is undone."""
    job = load_job(JOBS / "no-structure-pendulum.yaml")
    run_dir = str(tmp_path / "flat")
    outcome = run_job(job, run_dir)
    state = TreeStore(run_dir).read_tree()
    assert outcome.leaves == 1 and [n.node_id for n in state.leaves()] == ["0"]
    assert state.nodes["0"].split is False
    routes = CompositePolicy.load(run_dir).router.route_set(TreeStore(run_dir).read_contexts())
    assert np.all(routes == "0")
