"""A real two-node Ray cluster (deploy/local_cluster.sh, token auth on) and `ray job submit`."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pandas as pd
import pytest

from ctxtree.tree.store import TreeStore

from conftest import ROOT, tree_trials

SCRIPT = ROOT / "deploy" / "local_cluster.sh"
JOB = ROOT / "jobs" / "demo-toy.yaml"
# Four times the job's budget: a child then trains for about 20 s, several times as long as a
# trial process takes to start on the worker node. At the job's 8,000 steps a child ended in
# about 4 s, and Tune (reuse_actors) gave the other child the ended child's process on the
# head while the worker's was still starting, so both children ran on one node.
STEPS = 32_000


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    state = tmp_path_factory.mktemp("cluster")
    # the venv's `ray` and `python3`, also when the venv is not activated (as in CI)
    path = f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"
    env = {**os.environ, "PATH": path}
    subprocess.run(["bash", str(SCRIPT), "start", str(state)], check=True, timeout=300, env=env)
    for line in (state / "env").read_text().splitlines():
        key, value = line.removeprefix("export ").split("=", 1)
        env[key] = value
    env["RAY_USAGE_STATS_ENABLED"] = "0"
    yield state, env
    subprocess.run(["bash", str(SCRIPT), "stop", str(state)], check=False, timeout=120, env=env)


def _ray(env, *args: str, timeout: float = 900) -> subprocess.CompletedProcess:
    return subprocess.run(
        [shutil.which("ray", path=env["PATH"]) or "ray", *args],
        env=env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def _submit(env, run_dir: Path | str, *extra: str) -> subprocess.CompletedProcess:
    return _ray(
        env,
        "job",
        "submit",
        "--working-dir",
        ".",
        *extra,
        "--",
        "python",
        "-m",
        "ctxtree",
        "run",
        str(JOB),
        "--run-dir",
        str(run_dir),
        "--set",
        f"training.env_steps={STEPS}",
    )


def _wait_for_the_children(run_dir: Path, timeout: float = 600) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        trials = tree_trials(run_dir)
        if any((d / "result.json").exists() for n, d in trials.items() if n != "0"):
            return
        time.sleep(0.5)
    raise TimeoutError("the root's children never started")


def _timeline(run_dir: Path) -> str:
    """Each trial's node, pid, first and last report time: what a failed placement shows."""
    lines = []
    for node, trial in sorted(tree_trials(run_dir).items()):
        result = trial / "result.json"
        rows = [json.loads(r) for r in result.read_text().splitlines()] if result.exists() else []
        if rows:
            first, last = rows[0], rows[-1]
            lines.append(f"{node}: pid {first['pid']} {first['timestamp']}-{last['timestamp']}")
    return "\n".join(lines)


def _job_id(out: str) -> str:
    return next(w.strip("'") for w in out.split() if w.strip("'").startswith("raysubmit_"))


def _submit_until_the_children_train(env, run_dir: Path, *extra: str) -> str:
    """Submit without waiting, return the job id once the root's children are training."""
    first = _submit(env, run_dir, "--no-wait", *extra)
    assert first.returncode == 0, first.stderr[-2000:]
    job_id = _job_id(first.stdout + first.stderr)
    _wait_for_the_children(run_dir)
    return job_id


def test_submitted_job_builds_the_tree_on_both_nodes(cluster, tmp_path):
    _, env = cluster
    run_dir = tmp_path / "run"
    proc = _submit(env, run_dir)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "succeeded" in proc.stdout + proc.stderr
    nodes = pd.read_parquet(run_dir / "nodes.parquet").set_index("node_id")
    assert (nodes.status == "done").all() and len(nodes) == 3
    assert nodes.loc["0.0", "ray_node_id"] != nodes.loc["0.1", "ray_node_id"], _timeline(run_dir)


@pytest.mark.slow
def test_a_submitted_job_keeps_its_run_and_tune_storage_in_the_bucket(cluster, s3):
    _, env = cluster
    uri = f"{s3}/cluster-run"
    aws = {k: v for k, v in os.environ.items() if k.startswith("AWS_")}
    runtime_env = json.dumps({"env_vars": aws})  # the standard variables, for every node
    proc = _submit(env, uri, "--runtime-env-json", runtime_env)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    nodes = TreeStore(uri).read_tree().nodes
    assert set(nodes) == {"0", "0.0", "0.1"}
    assert all(n.status == "done" for n in nodes.values())
    assert nodes["0.0"].ray_node_id != nodes["0.1"].ray_node_id  # one trial on the worker
    for node in nodes.values():  # written by the trial's node, read back by the driver
        assert node.checkpoint.startswith(f"{uri}/tune/tree/")
    assert TreeStore(uri).run.local_path() is None


def test_requests_without_the_token_are_refused(cluster):
    state, env = cluster
    url = env["RAY_ADDRESS"] + "/api/jobs/"
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(url, timeout=30)
    assert refused.value.code == 401
    token = (state / "token").read_text().strip()
    ok = urllib.request.urlopen(
        urllib.request.Request(url, headers={"Authorization": f"Bearer {token}"}), timeout=30
    )
    assert ok.status == 200 and isinstance(json.loads(ok.read()), list)
    wrong = {k: v for k, v in env.items() if k != "RAY_AUTH_TOKEN_PATH"}
    wrong["RAY_AUTH_TOKEN"] = "0" * 64
    proc = _ray(wrong, "job", "submit", "--", "echo", "should-not-run", timeout=120)
    assert proc.returncode != 0 and "should-not-run" not in proc.stdout
    assert "token" in (proc.stdout + proc.stderr).lower()


@pytest.mark.slow
def test_job_stop_ends_like_ctrl_c_and_resubmitting_resumes(cluster, tmp_path):
    """`ray job stop` sends SIGTERM: with the stop wait of deploy/runtime_env.yaml the run
    stops as on Ctrl-C (one line, no traceback), its tree valid; resubmitting resumes."""
    _, env = cluster
    run_dir = tmp_path / "run"
    wait = json.dumps({"env_vars": {"RAY_JOB_STOP_WAIT_TIME_S": "30"}})
    job_id = _submit_until_the_children_train(env, run_dir, "--runtime-env-json", wait)
    live = subprocess.run(
        [sys.executable, "-m", "ctxtree", "status", str(run_dir)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    ).stdout
    assert "running" in live and "0.1" in live, live
    stop = _ray(env, "job", "stop", job_id, timeout=180)
    assert stop.returncode == 0, stop.stderr[-2000:]
    logs = _ray(env, "job", "logs", job_id, timeout=120).stdout
    assert "interrupted (SIGTERM) after" in logs and "resume with: ctxtree run" in logs, logs[
        -3000:
    ]
    assert "Traceback" not in logs, logs[-3000:]
    nodes = pd.read_parquet(run_dir / "nodes.parquet").set_index("node_id")
    assert nodes.loc["0", "status"] == "done" and set(nodes.status) <= {"done", "pending"}
    root = nodes.loc["0"]
    again = _submit(env, run_dir)
    assert again.returncode == 0, again.stdout[-3000:]
    assert "resuming" in again.stdout + again.stderr
    after = pd.read_parquet(run_dir / "nodes.parquet").set_index("node_id")
    assert (after.status == "done").all() and len(after) == 3
    assert after.loc["0", "checkpoint"] == root.checkpoint
    assert after.loc["0", "trial_end"] == root.trial_end


@pytest.mark.slow
def test_losing_the_worker_node_while_the_children_train_is_survived(cluster, tmp_path):
    state, env = cluster
    run_dir = tmp_path / "run"
    job_id = _submit_until_the_children_train(env, run_dir)
    subprocess.run(
        ["bash", str(SCRIPT), "stop-worker", str(state)], check=True, timeout=60, env=env
    )
    deadline = time.time() + 900
    status = ""
    while time.time() < deadline:
        res = _ray(env, "job", "status", job_id, timeout=60)
        status = (res.stdout + res.stderr).lower()  # the ray CLI logs its answer to stderr
        if "succeeded" in status or "failed" in status:
            break
        time.sleep(2)
    assert "succeeded" in status, _ray(env, "job", "logs", job_id).stdout[-4000:]
    nodes = pd.read_parquet(run_dir / "nodes.parquet").set_index("node_id")
    assert (nodes.status == "done").all() and len(nodes) == 3
