"""Algorithm 1 end to end on the Figure 2 toy env: the tree, its Parquet files, resume."""

from __future__ import annotations

import os
import re
import signal
import time
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
import yaml
from sklearn.metrics import adjusted_rand_score

from ctxtree.cli import main
from ctxtree.run_dir import KILL_AFTER_WRITE_ENV
from ctxtree.training.policy import load_module
from ctxtree.tree.store import TreeStore

from conftest import JOBS, ctxtree_process, tree_trials, wait_for


def _toy_job(tmp_path: Path, **tree) -> Path:
    data = yaml.safe_load((JOBS / "demo-toy.yaml").read_text())
    data["training"]["env_steps"] = 6000
    data["tree"] = {"max_depth": 2, "prune": False, **tree}
    # K fixed at the toy's two true groups: at 6k env steps some seeds' critics also value
    # c1's 1% effect and the silhouette then prefers K=3 (c2_high split by c1), which these
    # tests of the tree's mechanics do not need
    data["clustering"] = {"k": 2}
    path = tmp_path / "toy.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


_ctxtree = ctxtree_process


@pytest.fixture(scope="module")
def toy_run(tmp_path_factory):
    """The toy tree, with every trial also logged to MLflow (a file store in tmp)."""
    tmp = tmp_path_factory.mktemp("toy")
    run_dir = tmp / "run"
    job = _toy_job(tmp)
    data = yaml.safe_load(job.read_text())
    data["tracking"] = {"logger": "mlflow", "uri": (tmp / "mlruns").as_uri()}
    job.write_text(yaml.safe_dump(data))
    proc = _ctxtree("run", str(job), "--run-dir", str(run_dir))
    out, err = proc.communicate(timeout=900)
    assert proc.returncode == 0, err[-3000:]
    return run_dir, out, err


def test_root_splits_by_the_value_relevant_feature_and_children_stop(toy_run):
    run_dir, out, _ = toy_run
    nodes = pd.read_parquet(run_dir / "nodes.parquet").set_index("node_id")
    assert list(nodes.index) == ["0", "0.0", "0.1"]
    assert nodes.loc["0", "split"] and nodes.loc["0", "k"] == 2
    assert not nodes.loc["0.0", "split"] and not nodes.loc["0.1", "split"]
    assert (nodes["status"] == "done").all()
    assert "epsilon" in nodes.loc["0.0", "split_reason"]
    assert nodes.loc["0.0", "rule_value"] == pytest.approx(nodes.loc["0.0", "node_silhouette"])
    members = pd.read_parquet(run_dir / "members.parquet")
    contexts = pd.read_parquet(run_dir / "contexts.parquet").set_index("context_id")
    leaf = members[members.node_id != "0"].set_index("context_id")["node_id"]
    c2_high = (contexts.loc[leaf.index, "param_c2"] > 4.5).astype(int)
    assert adjusted_rand_score(c2_high, leaf) >= 0.9
    assert "0.1" in out and "leaf" in out  # the tree printed at the end


def test_members_partition_and_checkpoints_load(toy_run):
    run_dir, _, _ = toy_run
    state = TreeStore(str(run_dir)).read_tree()
    all_ids = set(state.nodes["0"].members)
    assert len(all_ids) == 40
    for node in state.nodes.values():
        kids = state.children(node.node_id)
        if kids:
            union = [c for k in kids for c in k.members]
            assert sorted(union) == sorted(node.members) and len(set(union)) == len(union)
        module = load_module(node.checkpoint)
        emb = module.context_embeddings(np.zeros((1, 2), dtype=np.float32))
        assert emb.shape == (1, 8)
    leaf_ids = [c for leaf in state.leaves() for c in leaf.members]
    assert sorted(leaf_ids) == sorted(all_ids)


def test_children_start_after_their_parent_is_trained(toy_run):
    run_dir, _, _ = toy_run
    nodes = pd.read_parquet(run_dir / "nodes.parquet").set_index("node_id")
    a, b = nodes.loc["0.0"], nodes.loc["0.1"]
    assert nodes.loc["0", "trial_end"] <= min(a.trial_start, b.trial_start)


def test_files_have_a_schema_version_and_read_in_duckdb(toy_run):
    run_dir, _, _ = toy_run
    for name in ("nodes", "members", "embeddings", "history", "contexts"):
        meta = pq.read_schema(run_dir / f"{name}.parquet").metadata
        assert meta[b"ctxtree.schema_version"] == b"1"
    rows = duckdb.sql(
        f"select node_id, count(*) from '{run_dir}/embeddings.parquet' "
        "group by node_id order by node_id"
    ).fetchall()
    assert rows == [("0", 40), ("0.0", 20), ("0.1", 20)]
    history = pd.read_parquet(run_dir / "history.parquet")
    assert set(history.node_id) == {"0", "0.0", "0.1"} and history.env_steps.max() >= 6000
    assert not list(run_dir.glob(".*.tmp"))


def test_the_output_is_ctxtree_s_own_and_tensorboard_reads_the_run_dir(toy_run):
    run_dir, out, err = toy_run
    for noise in ("Configuration for experiment", "View detailed", "WARNING", "Deprecat"):
        assert noise not in out + err, noise
    assert f"tensorboard --logdir {run_dir.resolve() / 'tune'}" in err
    # not a terminal: plain timestamped lines, no live view redrawn in place
    assert "\x1b[" not in err and "  node 0: " in err and "env steps, return" in err
    events = list((run_dir / "tune").rglob("events.out.tfevents.*"))
    assert len(events) == 3  # one per node's trial, inside the run directory
    assert all(b"return_mean" in e.read_bytes() for e in events)


def test_every_trial_is_an_mlflow_run_with_its_node_and_curve(toy_run):
    import mlflow

    run_dir, _, _ = toy_run
    client = mlflow.MlflowClient(tracking_uri=(run_dir.parent / "mlruns").as_uri())
    experiment = client.get_experiment_by_name("demo-toy")
    runs = client.search_runs([experiment.experiment_id])
    assert sorted(r.data.params["node_id"] for r in runs) == ["0", "0.0", "0.1"]
    for r in runs:
        assert r.data.tags["ctxtree.job"] == "demo-toy" and r.info.status == "FINISHED"
        curve = client.get_metric_history(r.info.run_id, "return_mean")
        assert len(curve) >= 3  # one point per training iteration


def test_tree_command_prints_the_tree(toy_run, capsys):
    run_dir, _, _ = toy_run
    assert main(["tree", str(run_dir)]) == 0
    out = capsys.readouterr().out
    assert "├─ 0.0" in out and "└─ 0.1" in out and "3 nodes, 2 leaves" in out


def test_another_job_on_the_same_run_dir_is_refused_and_nothing_changes(toy_run, tmp_path):
    run_dir, _, _ = toy_run
    before = {p.name: p.stat().st_mtime_ns for p in run_dir.iterdir()}
    other = yaml.safe_load(_toy_job(tmp_path).read_text())
    other["training"]["env_steps"] = 7000
    path = tmp_path / "other.yaml"
    path.write_text(yaml.safe_dump(other))
    proc = _ctxtree("run", str(path), "--run-dir", str(run_dir))
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2 and "config hash" in err
    assert {p.name: p.stat().st_mtime_ns for p in run_dir.iterdir()} == before


@pytest.mark.parametrize(
    ("section", "values", "field"),
    [
        ("clustering", {"k": 41}, "clustering.k"),
        ("tree", {"min_cluster_size": 25}, "tree.min_cluster_size"),
        ("clustering", {"method": "spectral"}, "clustering.method"),
    ],
)
def test_bad_tree_settings_exit_2_before_ray_starts(tmp_path, section, values, field):
    data = yaml.safe_load(_toy_job(tmp_path).read_text())
    data[section] = {**data.get(section, {}), **values}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    start = time.perf_counter()
    proc = _ctxtree("run", str(path), "--run-dir", str(tmp_path / "run"))
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2 and field in err, err
    assert not (tmp_path / "run").exists() and time.perf_counter() - start < 30


def test_sigkill_while_the_children_train_then_resume(tmp_path):
    job = _toy_job(tmp_path)
    run_dir = tmp_path / "run"
    proc = _ctxtree("run", str(job), "--run-dir", str(run_dir))

    def a_child_checkpointed() -> bool:
        trials = tree_trials(run_dir)
        return any(any(d.glob("checkpoint_*")) for n, d in trials.items() if n != "0")

    try:
        wait_for(a_child_checkpointed, timeout=600)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    root_before = pd.read_parquet(run_dir / "nodes.parquet").set_index("node_id").loc["0"]
    assert root_before.checkpoint.startswith("tune/tree/")  # stored relative to the run
    ckpt = run_dir / root_before.checkpoint
    ckpt_files = {p: p.stat().st_mtime_ns for p in ckpt.rglob("*") if p.is_file()}
    assert ckpt_files
    assert set(pd.read_parquet(run_dir / "nodes.parquet").status) == {"done", "pending"}

    watch = _ctxtree("status", str(run_dir), "--watch", "0.5")  # follows the resumed run
    again = _ctxtree("run", str(job), "--run-dir", str(run_dir))
    _, err = again.communicate(timeout=900)
    assert again.returncode == 0, err[-3000:]
    assert "resuming" in err and "restoring the tree's trials" in err
    watched, watch_err = watch.communicate(timeout=60)  # it ends by itself with the run
    assert watch.returncode == 0, watch_err[-3000:]
    frames = watched.split("-- ")[1:]
    assert len(frames) >= 2 and re.search(r"^0\.[01]\s+(pending|running) ", frames[0], re.M)
    assert "3 done, 0 running, 0 pending" in frames[-1]
    nodes = pd.read_parquet(run_dir / "nodes.parquet").set_index("node_id")
    assert (nodes.status == "done").all() and list(nodes.index) == ["0", "0.0", "0.1"]
    root_after = nodes.loc["0"]
    for col in ("checkpoint", "env_steps", "trial_start", "trial_end", "final_return"):
        assert root_after[col] == root_before[col], col
    assert {p: p.stat().st_mtime_ns for p in ckpt.rglob("*") if p.is_file()} == ckpt_files
    assert "node 0: training" not in err  # the root was not retrained


def test_a_node_that_keeps_failing_is_marked_failed_and_the_run_exits_1(tmp_path):
    job = _toy_job(tmp_path, init="parent", max_failures=1)
    run_dir = tmp_path / "run"
    proc = _ctxtree(
        "run", str(job), "--run-dir", str(run_dir), extra_env={"CTXTREE_FAULT_NODES": "0.1"}
    )
    out, err = proc.communicate(timeout=900)
    assert proc.returncode == 1, err[-3000:]
    nodes = pd.read_parquet(run_dir / "nodes.parquet").set_index("node_id")
    assert nodes.loc["0", "status"] == "done" and nodes.loc["0.0", "status"] == "done"
    assert nodes.loc["0.1", "status"] == "failed"
    assert "fault injected into node 0.1" in nodes.loc["0.1", "error"]
    assert "failed" in out and "0.1" in out  # the stored tree is printed all the same


def test_children_start_from_the_parent_weights_but_keep_their_own_statistics(ray_local, tmp_path):
    import torch
    from ray.rllib.core import DEFAULT_MODULE_ID

    from ctxtree.envs.contexts import sample_contexts
    from ctxtree.job import load_job
    from ctxtree.training.algorithm import build_algorithm_config
    from ctxtree.tree.trial import _init_from_parent

    job = load_job(JOBS / "demo-toy.yaml")
    contexts = sample_contexts(job.contexts)
    parent = build_algorithm_config(job=job, contexts=contexts).build_algo()
    parent.train()
    parent.save_to_path(tmp_path / "parent")
    parent.stop()
    child_contexts = contexts.subset(contexts.ids[:20])
    child = build_algorithm_config(job=job, contexts=child_contexts).build_algo()
    try:
        _init_from_parent(child, str(tmp_path / "parent"))

        def state(learner):
            return {k: v.clone() for k, v in learner.module[DEFAULT_MODULE_ID].state_dict().items()}

        got = next(iter(child.learner_group.foreach_learner(state))).get()
        want = load_module(tmp_path / "parent").state_dict()
        torch.testing.assert_close(got["actor.0.weight"], want["actor.0.weight"])
        torch.testing.assert_close(got["towers.weights.1"], want["towers.weights.1"])
        own_mean = torch.as_tensor(child_contexts.observed.mean(0))
        torch.testing.assert_close(got["context_norm.mean"], own_mean)
        assert not torch.allclose(got["context_norm.mean"], want["context_norm.mean"])
        runner = child.env_runner.module.state_dict()
        torch.testing.assert_close(runner["actor.0.weight"], want["actor.0.weight"])
    finally:
        child.stop()


def test_a_tuner_can_train_f0_baseline_nodes(ray_local, tmp_path):
    from ray import tune

    from ctxtree.envs.contexts import sample_contexts
    from ctxtree.job import parse_job
    from ctxtree.models.f0 import F0Module
    from ctxtree.tree.trial import FixedPlans, plan_trial, trial_trainable

    data = yaml.safe_load((JOBS / "demo-toy.yaml").read_text())
    data["training"]["env_steps"] = 1000
    job = parse_job(data)
    contexts = sample_contexts(job.contexts)
    plan = plan_trial(job, node_id="base", members=contexts.ids.tolist(), architecture="f0")
    tuner = tune.Tuner(
        trial_trainable(job=job, contexts=contexts, plans=FixedPlans({"base": plan})),
        param_space={"node_id": tune.grid_search(["base"])},
        run_config=tune.RunConfig(storage_path=str(tmp_path), name="f0", verbose=0),
    )
    result = tuner.fit()[0]
    assert result.error is None and result.metrics["env_steps"] >= 1000
    assert isinstance(load_module(result.checkpoint.path), F0Module)


def test_a_tree_killed_before_its_first_trial_was_saved_resumes_with_its_nodes(ray_local, tmp_path):
    """A kill before Tune's first save leaves the experiment's directory without its state
    (a trial directory at most), which must resume into the whole tree."""
    from ctxtree.envs.contexts import sample_contexts
    from ctxtree.job import load_job
    from ctxtree.tree.driver import _new_tree, run_job

    job = load_job(_toy_job(tmp_path, max_depth=1))
    contexts = sample_contexts(job.contexts)
    store = TreeStore(str(tmp_path / "run"))
    store.start_or_resume(job, contexts, _new_tree(job, contexts))
    (tmp_path / "run" / "tune" / "tree" / "train_node_00000").mkdir(parents=True)
    outcome = run_job(job, str(tmp_path / "run"))
    nodes = store.read_tree().nodes
    assert outcome.ok and set(nodes) == {"0", "0.0", "0.1"}, [n.error for n in nodes.values()]


def test_baselines_killed_before_their_first_trial_was_saved_resume_with_their_nodes(
    ray_local, tmp_path
):
    """The same for the baselines' Tuner, whose param space tuner.pkl leaves out (seen in
    CI: restored as one trial without a node id, KeyError 'node_id')."""
    from ctxtree.envs.contexts import sample_contexts
    from ctxtree.job import parse_job
    from ctxtree.tree.node import NodeRecord, NodeStatus
    from ctxtree.tree.store import TreeState
    from ctxtree.tree.trial import plan_trial
    from ctxtree.tree.tuners import policies_tuner, train_policies

    data = yaml.safe_load((JOBS / "demo-toy.yaml").read_text())
    data["training"]["env_steps"] = 1000
    job = parse_job(data)
    contexts = sample_contexts(job.contexts)
    store = TreeStore(str(tmp_path / "run"))
    nodes = [
        NodeRecord(f"b{j}", None, 0, "ppo", n_contexts=20, members=list(range(20 * j, 20 * j + 20)))
        for j in range(2)
    ]
    plans = [plan_trial(job, node_id=n.node_id, members=n.members) for n in nodes]
    policies_tuner(job=job, store=store, contexts=contexts, nodes=nodes, plans=plans)  # never fit
    state = TreeState(nodes={n.node_id: n for n in nodes})
    train_policies(job=job, store=store, contexts=contexts, nodes=nodes, state=state, plans=plans)
    assert [n.status for n in nodes] == [NodeStatus.DONE, NodeStatus.DONE], [n.error for n in nodes]


def test_a_start_killed_between_its_first_writes_is_never_taken_for_a_run(tmp_path):
    data = yaml.safe_load(_toy_job(tmp_path, max_depth=0).read_text())
    data["training"]["env_steps"] = 2000
    job = tmp_path / "small.yaml"
    job.write_text(yaml.safe_dump(data))
    run_dir = tmp_path / "run"
    # SIGKILL right after each of the start's writes, in the order they happen
    for point in ("contexts.parquet", "nodes.parquet", "history.parquet", "job.json"):
        proc = _ctxtree(
            "run", str(job), "--run-dir", str(run_dir), extra_env={KILL_AFTER_WRITE_ENV: point}
        )
        proc.communicate(timeout=300)
        assert proc.returncode == -signal.SIGKILL, point
        assert (run_dir / point).exists()
        bound = (run_dir / "job.json").exists()
        assert bound == (point == "job.json"), f"bound after {point}"
        if bound:  # the binding comes last: everything it promises is there
            assert set(pd.read_parquet(run_dir / "nodes.parquet").status) == {"pending"}
    done = _ctxtree("run", str(job), "--run-dir", str(run_dir))
    _, err = done.communicate(timeout=600)
    assert done.returncode == 0, err[-3000:]
    nodes = pd.read_parquet(run_dir / "nodes.parquet").set_index("node_id")
    assert list(nodes.index) == ["0"] and nodes.loc["0", "status"] == "done"
    assert nodes.loc["0", "env_steps"] >= 2000


@pytest.mark.slow
def test_a_small_clusters_children_train_while_its_large_sibling_still_does(tmp_path):
    """Siblings train side by side, and there is no level barrier: the 40-context child's
    children start before the 160-context child (four times its budget) is done.

    The root's budget is three times the job's so that the large child trains for longer than the
    second trial process takes to start (about 7 s on 2 CPUs: its imports and first build,
    bench/results/node_overhead.json); at the job's 20k the small child's children could
    start only just after it, and the test would measure that start-up, not the schedule."""
    run_dir = tmp_path / "run"
    job = str(JOBS / "unbalanced-toy.yaml")
    proc = _ctxtree("run", job, "--run-dir", str(run_dir), "--set", "training.env_steps=60000")
    _, err = proc.communicate(timeout=900)
    assert proc.returncode == 0, err[-3000:]
    nodes = pd.read_parquet(run_dir / "nodes.parquet").set_index("node_id")
    assert len(nodes) == 7 and (nodes.status == "done").all()
    children = nodes[nodes.depth == 1].sort_values("n_contexts")
    small, large = children.index
    assert list(children.n_contexts) == [40, 160]
    a, b = nodes.loc[small], nodes.loc[large]
    assert max(a.trial_start, b.trial_start) < min(a.trial_end, b.trial_end)
    grandchildren = nodes[nodes.parent_id == small]
    assert len(grandchildren) == 2
    assert grandchildren.trial_start.min() < nodes.loc[large, "trial_end"]


def test_a_trial_reads_its_nodes_plan_from_the_store_and_none_once_it_is_recorded(tmp_path):
    from ctxtree.envs.contexts import sample_contexts
    from ctxtree.job import load_job
    from ctxtree.tree.driver import _new_tree
    from ctxtree.tree.node import NodeRecord, NodeStatus
    from ctxtree.tree.trial import StoredPlans, node_budget

    job = load_job(_toy_job(tmp_path, init="parent", budget="proportional"))
    contexts = sample_contexts(job.contexts)
    store = TreeStore(str(tmp_path / "run"))
    state, _ = store.start_or_resume(job, contexts, _new_tree(job, contexts))
    plans = StoredPlans(job=job, run_dir=store.run.location)
    assert plans.plan("0").context_ids == tuple(range(40)) and plans.plan("0.0") is None
    root = state.nodes["0"]
    root.status, root.checkpoint, root.split = NodeStatus.DONE, str(tmp_path / "ckpt"), True
    child = NodeRecord("0.0", "0", 1, "ppo", n_contexts=10, members=list(range(10)))
    state.nodes["0.0"] = child
    store.write_tree(state)
    plan = plans.plan("0.0")
    assert plans.plan("0") is None  # recorded: a resumed trial of it trains nothing
    assert plan.context_ids == tuple(range(10)) and plan.parent_checkpoint == root.checkpoint
    assert plan.env_steps == node_budget(job, 10)
