"""A cell's baselines as side trials of its tree's experiment: each offered only once what it
starts from exists, the tree's own nodes first, and their checkpoints found again from the
baselines' store (they live in the tree's experiment, a sibling directory)."""

from __future__ import annotations

from ctxtree.envs.contexts import sample_contexts
from ctxtree.experiments.baseline_trials import BaselinePlans, BaselineTrials
from ctxtree.experiments.runner import cell_job, cells_of, methods_of
from ctxtree.job import load_job
from ctxtree.tree.algorithm1 import Algorithm1, TrialOutcome
from ctxtree.tree.driver import ROOT_ID
from ctxtree.tree.node import NodeRecord, NodeStatus
from ctxtree.tree.side_work import RoutedPlans, WithSideWork, routed_plans
from ctxtree.tree.store import TreeState, TreeStore
from ctxtree.tree.trial import StoredPlans

from conftest import JOBS


def _cell(tmp_path, *, init: str = "continue"):
    job = load_job(JOBS / "toy-comparison.yaml")
    job = job.model_copy(update={"tree": job.tree.model_copy(update={"init": init})})
    cj = cell_job(job, cells_of(job)[0])
    contexts = sample_contexts(cj.contexts)
    root = NodeRecord(
        ROOT_ID, None, 0, "ppo", n_contexts=len(contexts), members=[int(c) for c in contexts.ids]
    )
    tree_store = TreeStore(str(tmp_path / "algo1"))
    state = tree_store.start_or_resume(cj, contexts, TreeState(nodes={ROOT_ID: root})).state
    tree = Algorithm1(job=cj, store=tree_store, contexts=contexts, state=state)
    side = BaselineTrials(
        job=cj,
        contexts=contexts,
        run_dir=str(tmp_path / "baselines"),
        methods=[m for m in methods_of(job) if m != "algo1"],
        tree_dir=str(tmp_path / "algo1"),
    )
    return cj, tree, side


def _offers(side: BaselineTrials, tree: Algorithm1) -> list[str]:
    out = []
    while (node_id := side.next(tree)) is not None:
        out.append(node_id)
    return out


def _root_trained(tree: Algorithm1, tmp_path, *, env_steps: int) -> NodeRecord:
    root = tree.state.nodes[ROOT_ID]
    root.move_to(NodeStatus.DONE)
    root.env_steps = env_steps  # its split still to be decided: the tree goes on
    root.checkpoint = str(tmp_path / "algo1" / "tune" / "tree" / "trial" / "checkpoint_000001")
    tree.store.write_tree(tree.state)
    return root


def test_baselines_start_once_what_they_start_from_exists(tmp_path):
    job, tree, side = _cell(tmp_path)
    assert job.tree.init == "continue"
    first = _offers(side, tree)  # the root still pending: nothing starts from it yet
    assert first and all(
        not i.startswith("base_fair") and not i.startswith(("direct-f1", "oracle-f1"))
        for i in first
    )
    assert "base" in first and "base-f1" in first
    root = _root_trained(tree, tmp_path, env_steps=3000)
    after_root = _offers(side, tree)  # the F1 cluster baselines start from the root
    assert after_root and all(i.startswith(("direct-f1", "oracle-f1")) for i in after_root)
    stored = TreeStore(str(tmp_path / "baselines")).read_nodes().nodes
    assert all(stored[i].start_steps == 3000 for i in after_root)
    plan = BaselinePlans(job, str(tmp_path / "baselines"), str(tmp_path / "algo1"))
    assert plan.plan(after_root[0]).restore_from == root.checkpoint  # read in the trial
    assert not _offers(side, tree)  # base_fair waits for the tree's total
    root.split = False  # the root does not split: the tree is finished
    assert tree.finished()
    fair = _offers(side, tree)
    assert sorted(fair) == ["base_fair", "base_fair-f1"]
    assert plan.plan("base_fair").env_steps == 3000  # the tree's total, root included
    assert not side.finished() and side.busy()


def test_the_tree_goes_first_and_the_run_ends_with_the_last_side_trial(tmp_path):
    _, tree, side = _cell(tmp_path, init="scratch")
    source = WithSideWork(tree, side)
    assert source.next().node_id == ROOT_ID  # the tree's node before any baseline
    offered = source.next()
    assert offered.node_id == "base" and not offered.finished
    source.running({ROOT_ID, "base"})
    assert side.live == {"base"} and tree.live == {ROOT_ID}
    source.trained(TrialOutcome("base", None, {}, "boom"))  # to its owner: base failed
    assert side.state.nodes["base"].status == NodeStatus.FAILED
    assert tree.state.nodes[ROOT_ID].status == NodeStatus.PENDING


def test_side_trials_read_their_plans_from_the_side_and_tree_nodes_from_the_tree(tmp_path):
    job, _, side = _cell(tmp_path)
    tree_plans = StoredPlans(job=job, run_dir=str(tmp_path / "algo1"))
    routed = routed_plans(tree_plans, side)
    assert isinstance(routed, RoutedPlans) and routed.side_ids == side.trial_ids
    assert routed.plan(ROOT_ID).node_id == ROOT_ID  # the tree's pending root, from its store
    assert routed.plan("base").architecture == "f0"  # pi_base with the paper's critic
    assert routed_plans(tree_plans, None) is tree_plans


def test_a_checkpoint_of_a_sibling_run_is_stored_relative_to_their_parent(tmp_path):
    """The baselines' checkpoints are in the tree's experiment: the cell moves as one."""
    cell = tmp_path / "cell"
    store = TreeStore(str(cell / "baselines"))
    node = NodeRecord("base", None, 0, "ppo", "done", 1, members=[0])
    node.checkpoint = str(cell / "algo1" / "tune" / "tree" / "t" / "checkpoint_000002")
    store.write_tree(TreeState(nodes={"base": node}))
    raw = TreeStore(str(cell / "baselines")).run.read_table("nodes.parquet").to_pylist()
    assert raw[0]["checkpoint"] == "../algo1/tune/tree/t/checkpoint_000002"
    moved = TreeStore(str(tmp_path / "elsewhere" / "baselines"))
    (tmp_path / "elsewhere").mkdir()
    (cell / "baselines").rename(tmp_path / "elsewhere" / "baselines")
    back = moved.read_nodes().nodes["base"].checkpoint
    assert back == str(
        tmp_path / "elsewhere" / "algo1" / "tune" / "tree" / "t" / "checkpoint_000002"
    )
