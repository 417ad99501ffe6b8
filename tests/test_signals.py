"""SIGINT and SIGTERM end a real run cleanly: one line, exit 130 / 143 within 20 s, no
traceback, and a rerun resumes without retraining what was finished."""

from __future__ import annotations

import os
import signal
import time

import pandas as pd

from conftest import ctxtree_process, toy_job_file, tree_trials, wait_for


def _stop(proc, sig: int) -> tuple[int, str, float]:
    start = time.time()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err, time.time() - start


def test_sigint_then_sigterm_stop_a_run_and_the_rerun_finishes_it(tmp_path):
    job, run_dir = toy_job_file(tmp_path, env_steps=6000), tmp_path / "run"

    def training(node: str):
        return lambda: node in tree_trials(run_dir)

    first = ctxtree_process("run", str(job), "--run-dir", str(run_dir))
    try:
        wait_for(training("0"), timeout=300)
        code, err, took = _stop(first, signal.SIGINT)
    finally:
        if first.poll() is None:
            os.killpg(first.pid, signal.SIGKILL)
    assert code == 130, err[-3000:]
    assert took < 20
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if "interrupted" in line]
    assert len(lines) == 1 and f"resume with: ctxtree run {job} --run-dir {run_dir}" in lines[0]
    assert not (run_dir / "lease.json").exists()  # the lease was given back

    second = ctxtree_process("run", str(job), "--run-dir", str(run_dir))
    try:
        wait_for(training("0.0"), timeout=600)  # the root is done, a child trains
        root = pd.read_parquet(run_dir / "nodes.parquet").set_index("node_id").loc["0"]
        code, err, took = _stop(second, signal.SIGTERM)
    finally:
        if second.poll() is None:
            os.killpg(second.pid, signal.SIGKILL)
    assert code == 143, err[-3000:]
    assert took < 20 and "Traceback" not in err and "interrupted (SIGTERM) after" in err

    third = ctxtree_process("run", str(job), "--run-dir", str(run_dir))
    _, err = third.communicate(timeout=900)
    assert third.returncode == 0, err[-3000:]
    nodes = pd.read_parquet(run_dir / "nodes.parquet").set_index("node_id")
    assert (nodes.status == "done").all() and len(nodes) == 3
    for col in ("checkpoint", "env_steps", "trial_start"):
        assert nodes.loc["0", col] == root[col], col  # the root was not retrained
