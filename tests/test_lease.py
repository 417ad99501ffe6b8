"""One writer per run directory: a second writer is refused naming the holder, a stale lease
is taken over with a warning, readers need none; on local disk and on S3 (moto)."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from dataclasses import asdict

import pytest

from ctxtree.config.base import ConfigError
from ctxtree.lease import Lease, acquire, holding, read_lease, release
from ctxtree.run_dir import LEASE_FILE, RunDir

from conftest import JOBS


def _foreign_lease(run: RunDir, *, pid: int, heartbeat: float, host: str | None = None) -> None:
    lease = Lease(host or socket.gethostname(), pid, heartbeat, heartbeat, "other", "ctxtree run")
    run.write_json(LEASE_FILE, asdict(lease))


def test_a_second_run_on_a_held_directory_exits_2_naming_the_holder(tmp_path):
    run_dir = tmp_path / "run"
    holder = subprocess.Popen(["sleep", "60"])  # a live process of this host holds it
    try:
        _foreign_lease(RunDir(str(run_dir)), pid=holder.pid, heartbeat=time.time())
        out = subprocess.run(
            [
                sys.executable,
                "-m",
                "ctxtree",
                "run",
                str(JOBS / "demo-toy.yaml"),
                "--run-dir",
                str(run_dir),
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        holder.kill()
    assert out.returncode == 2
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, out.stderr
    assert f"pid {holder.pid}" in lines[0] and "--take-over" in lines[0]
    assert sorted(p.name for p in run_dir.iterdir()) == [LEASE_FILE]  # nothing written
    assert json.loads((run_dir / LEASE_FILE).read_text())["token"] == "other"


def test_a_stale_or_orphaned_lease_is_taken_over_with_a_warning(tmp_path, capsys):
    run = RunDir(str(tmp_path / "run"))
    _foreign_lease(run, pid=1, heartbeat=time.time() - 3600, host="elsewhere")  # silent 1 h
    lease = acquire(run, command="test")
    assert read_lease(run).token == lease.token
    assert "stale" in capsys.readouterr().err
    release(run, lease)
    assert read_lease(run) is None
    dead = subprocess.Popen(["true"])
    dead.wait()
    _foreign_lease(run, pid=dead.pid, heartbeat=time.time())  # fresh, but its holder is gone
    taken = acquire(run, command="test")
    assert read_lease(run).token == taken.token != "other"


def test_a_live_lease_refuses_unless_taken_over(tmp_path):
    run = RunDir(str(tmp_path / "run"))
    _foreign_lease(run, pid=1, heartbeat=time.time(), host="elsewhere")
    with pytest.raises(ConfigError, match="held by another writer: host elsewhere pid 1"):
        acquire(run, command="test")
    assert read_lease(run).token == "other"
    assert acquire(run, command="test", take_over=True).token != "other"


def test_holding_renews_nothing_for_readers_and_leaves_no_empty_directory(tmp_path):
    path = tmp_path / "fresh"
    with holding(str(path), command="test") as lease:
        assert read_lease(RunDir(str(path))).pid == lease.pid
    assert not path.exists()  # refused or done before writing: no empty directory left


def test_a_held_bucket_refuses_a_second_writer(s3):
    run = RunDir(f"{s3}/leased")
    first = acquire(run, command="first")
    with pytest.raises(ConfigError, match="held by another writer"):
        acquire(run, command="second")
    release(run, first)
    second = acquire(run, command="second")
    assert read_lease(run).token == second.token
    release(run, second)
