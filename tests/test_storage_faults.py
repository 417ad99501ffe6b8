"""Storage faults with real parts: the disk fills up during a run (a small tmpfs, as root in
CI; or a trial told that the disk is full) -> one ctxtree line, exit 2, every stored file
intact; the rerun after space returns finishes the tree without retraining what was stored."""

from __future__ import annotations

import os
import subprocess

import pandas as pd
import pyarrow.parquet as pq
import pytest

from ctxtree.faults import FULL_NODES_ENV

from conftest import ctxtree_process, toy_job_file

needs_root = pytest.mark.skipif(os.geteuid() != 0, reason="mounting a tmpfs needs root (CI is)")


@pytest.fixture
def small_disk(tmp_path):
    mount = tmp_path / "disk"
    mount.mkdir()
    # the start and the root's trial fit (~0.5 MB), the children's checkpoints do not
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=900k", "tmpfs", str(mount)], check=True)
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


def _rerun_finishes(job, run_dir, stored: pd.DataFrame) -> str:
    """The rerun exits 0 with every node done and the stored root not retrained; its stderr."""
    again = ctxtree_process("run", str(job), "--run-dir", str(run_dir))
    _, err = again.communicate(timeout=900)
    assert again.returncode == 0, err[-3000:]
    nodes = pd.read_parquet(run_dir / "nodes.parquet").set_index("node_id")
    assert (nodes.status == "done").all() and len(nodes) == 3
    assert nodes.loc["0", "trial_start"] == stored.loc["0", "trial_start"]  # not retrained
    return err


@needs_root
def test_a_full_disk_stops_the_run_in_one_line_and_the_rerun_finishes_it(small_disk, tmp_path):
    job = toy_job_file(tmp_path)
    run_dir = small_disk / "run"
    first = ctxtree_process("run", str(job), "--run-dir", str(run_dir))
    _, err = first.communicate(timeout=900)
    assert first.returncode == 2, err[-3000:]
    ours = [line for line in err.splitlines() if line.startswith("ctxtree:")]
    assert len(ours) == 1 and "storage full" in ours[0]
    tune_noise = [line for line in err.splitlines() if "ERROR" in line or "Traceback" in line]
    assert not tune_noise, tune_noise[:3]  # Tune's own lines about it are kept off the console
    assert f"resume with: ctxtree run {job} --run-dir {run_dir}" in ours[0]
    for path in run_dir.glob("*.parquet"):
        pq.read_table(path)  # every stored file reads
    stored = pd.read_parquet(run_dir / "nodes.parquet").set_index("node_id")
    assert stored.loc["0", "status"] == "done" and "pending" in set(stored.status)
    assert "failed" not in set(stored.status)  # a full disk is not the nodes' fault

    subprocess.run(["mount", "-o", "remount,size=64m", str(small_disk)], check=True)
    err = _rerun_finishes(job, run_dir, stored)
    assert "node 0: training" not in err


def test_a_run_stopped_by_a_full_disk_after_its_last_save_is_resumed_whole(tmp_path):
    """Tune saves the searcher's "finished" with the experiment: a run stopped by a full disk
    whose experiment state was saved after the tree stopped asking for trials (every time
    here: the disk is only said to be full, so every save succeeds) still trains the rest."""
    job = toy_job_file(tmp_path)
    run_dir = tmp_path / "run"
    first = ctxtree_process(
        "run", str(job), "--run-dir", str(run_dir), extra_env={FULL_NODES_ENV: "0.0"}
    )
    _, err = first.communicate(timeout=900)
    assert first.returncode == 2, err[-3000:]
    assert "storage full" in err and "node 0.0" in err
    stored = pd.read_parquet(run_dir / "nodes.parquet").set_index("node_id")
    assert stored.loc["0", "status"] == "done" and stored.loc["0.0", "status"] == "pending"

    _rerun_finishes(job, run_dir, stored)
