"""Run directories on object storage: the CLI against a real S3-compatible server (moto).

The server is moto's standalone one, started here on 127.0.0.1 and reached as any S3 store
is, through the standard AWS environment variables (``AWS_ENDPOINT_URL`` and credentials),
which pyarrow's S3 filesystem, Tune's storage and RLlib's checkpoints all read.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.fs as pafs
import pytest

from ctxtree.config import ConfigError
from ctxtree.run_dir import RunDir, open_run, resolve
from ctxtree.storage_errors import RETRY_ENV, retrying
from ctxtree.tree.composite import CompositePolicy
from ctxtree.tree.store import TreeStore
from cuttable_proxy import CuttableProxy

from conftest import ctxtree_process, free_port, post_json, serving, toy_job_file


def _keys(uri: str) -> list[str]:
    """Every file below ``uri`` in the bucket, relative to it."""
    fs, inside = resolve(uri)
    infos = fs.get_file_info(pafs.FileSelector(inside, recursive=True, allow_not_found=True))
    return sorted(i.path[len(inside) + 1 :] for i in infos if i.type == pafs.FileType.File)


def test_run_dir_files_are_atomic_on_s3(s3):
    run = RunDir(f"{s3}/files")
    run.write_table("t.parquet", pa.table({"a": [1, 2, 3]}))
    run.write_json("j.json", {"x": 1})
    assert run.read_table("t.parquet")["a"].to_pylist() == [1, 2, 3]
    assert run.read_json("j.json") == {"x": 1} and run.local_path() is None
    assert _keys(f"{s3}/files") == ["j.json", "t.parquet"]  # no temporary file left
    with pytest.raises(ConfigError, match=f"{s3}/nothing"):
        open_run(f"{s3}/nothing")


def test_a_reader_racing_the_writer_on_s3_reads_whole_versions(s3):
    """One process rewrites nodes.parquet while another polls it (``ctxtree status`` on a
    live run): every read is one whole version, never the size of one and the bytes of the
    next (a CI run failed on "Parquet magic bytes not found in footer"); a file corrupt at
    rest is still refused."""
    run = RunDir(f"{s3}/race")
    versions = [pa.table({"a": list(range(n))}) for n in (10, 5000)]
    run.write_table("nodes.parquet", versions[0])
    done = threading.Event()

    def write() -> None:
        for i in range(100):  # a replace every 50 ms or so: far more often than a run's
            run.write_table("nodes.parquet", versions[i % 2])
            time.sleep(0.02)
        done.set()

    writer = threading.Thread(target=write, daemon=True)
    writer.start()
    reads = 0
    while not done.is_set():
        assert run.read_table("nodes.parquet").num_rows in (10, 5000)
        reads += 1
    writer.join()
    assert reads >= 20
    fs, inside = resolve(f"{s3}/race/nodes.parquet")
    with fs.open_output_stream(inside) as out:
        out.write(b"not parquet at all")
    with pytest.raises(ConfigError, match=r"race/nodes\.parquet': unreadable"):
        run.read_table("nodes.parquet")


def _root_done(run: RunDir) -> bool:
    if not run.exists("nodes.parquet"):
        return False
    nodes = run.read_table("nodes.parquet").to_pandas().set_index("node_id")
    return nodes.loc["0", "status"] == "done" and len(nodes) > 1


def _wait_for_root(run: RunDir, proc) -> None:
    """Until the root is trained and its children stored (the run still going)."""
    deadline = time.time() + 600
    while not _root_done(run):
        assert time.time() < deadline and proc.poll() is None, proc.stderr.read()[-3000:]
        time.sleep(0.5)


@pytest.fixture(scope="module")
def s3_run(s3, tmp_path_factory) -> str:
    """A toy tree run into the bucket, SIGKILLed after its root and resumed to the end."""
    uri = f"{s3}/toy"
    job = toy_job_file(tmp_path_factory.mktemp("s3job"))
    first = ctxtree_process("run", str(job), "--run-dir", uri)
    run = RunDir(uri)
    try:
        _wait_for_root(run, first)
    finally:
        os.killpg(first.pid, signal.SIGKILL)
        first.wait()
    root = run.read_table("nodes.parquet").to_pandas().set_index("node_id").loc["0"]
    again = ctxtree_process("run", str(job), "--run-dir", uri)
    _, err = again.communicate(timeout=900)
    assert again.returncode == 0, err[-3000:]
    assert "resuming" in err and "node 0: training" not in err  # the root was not retrained
    after = run.read_table("nodes.parquet").to_pandas().set_index("node_id").loc["0"]
    assert (after.trial_start, after.checkpoint) == (root.trial_start, root.checkpoint)
    return uri


def test_a_run_lives_in_the_bucket_with_its_checkpoints(s3_run):
    keys = _keys(s3_run)
    for name in ("job.json", "contexts.parquet", "nodes.parquet", "members.parquet"):
        assert name in keys
    nodes = TreeStore(s3_run).read_tree().nodes
    assert set(nodes) == {"0", "0.0", "0.1"}
    for node in nodes.values():
        assert node.status == "done" and node.checkpoint.startswith(f"{s3_run}/tune/")
    assert any(k.startswith("tune/tree/") and "/checkpoint_" in k for k in keys)


def test_tree_and_status_read_the_bucket(s3_run):
    tree = ctxtree_process("tree", s3_run)
    out, err = tree.communicate(timeout=120)
    assert tree.returncode == 0 and "└─ 0.1" in out and "3 nodes, 2 leaves" in out, err
    status = ctxtree_process("status", s3_run, "--json")
    out, err = status.communicate(timeout=120)
    assert status.returncode == 0, err
    rows = [json.loads(line) for line in out.splitlines()]
    assert {r["node_id"]: r["status"] for r in rows} == {
        "0": "done",
        "0.0": "done",
        "0.1": "done",
    }
    missing = ctxtree_process("tree", f"{s3_run}-missing")
    _, err = missing.communicate(timeout=120)
    assert missing.returncode == 2 and f"{s3_run}-missing" in err and "Traceback" not in err


def test_report_from_the_bucket_to_disk_and_to_the_bucket(s3_run, tmp_path):
    local = ctxtree_process("report", s3_run, "--out", str(tmp_path / "report"))
    _, err = local.communicate(timeout=300)
    assert local.returncode == 0, err[-2000:]
    written = sorted(p.name for p in (tmp_path / "report").iterdir())
    assert "index.html" in written and "tree.png" in written
    remote = ctxtree_process("report", s3_run)
    out, err = remote.communicate(timeout=300)
    assert remote.returncode == 0 and f"{s3_run}/report/index.html" in out, err[-2000:]
    assert [k for k in _keys(s3_run) if k.startswith("report/")] == [
        f"report/{name}" for name in written
    ]


def test_the_composite_policy_loads_and_serves_from_the_bucket(s3_run):
    policy = CompositePolicy.load(s3_run)
    contexts = TreeStore(s3_run).read_contexts()
    rng = np.random.default_rng(0)
    obs = rng.uniform(size=(len(contexts.observed), 3)).astype(np.float32)
    expected = policy.act_with_leaves(obs, contexts.observed)
    leaves = pd.Series(expected.leaves).astype(str)
    assert set(leaves) == {"0.0", "0.1"}
    with serving(s3_run) as (base, _, tree):
        assert tree["leaves"] == ["0.0", "0.1"]
        body = {"obs": obs.tolist(), "context": contexts.observed.tolist()}
        status, answer = post_json(base + "/act", json.dumps(body).encode())
    assert status == 200 and answer["actions"] == expected.actions.tolist()
    assert answer["leaves"] == leaves.tolist()


def test_a_store_that_comes_back_is_waited_for():
    calls = []

    def flaky() -> str:
        calls.append(1)
        if len(calls) < 3:
            raise OSError("AWS Error NETWORK_CONNECTION during HeadObject operation: curlCode: 7")
        return "stored"

    assert retrying(flaky, what="reading x", seconds=30) == "stored" and len(calls) == 3
    with pytest.raises(OSError, match="NETWORK_CONNECTION"):
        retrying(lambda: flaky() if calls.clear() is None else "", what="x", seconds=0)
    with pytest.raises(OSError, match="Access Denied"):  # not an outage: raised at once
        retrying(lambda: (_ for _ in ()).throw(OSError("Access Denied")), what="x", seconds=30)


def _behind_a_proxy(*, retry_s: int) -> tuple[CuttableProxy, dict[str, str]]:
    """A cuttable proxy in front of the module's S3 server, and the environment that sends
    a run through it with a retry window of ``retry_s``."""
    moto_port = int(os.environ["AWS_ENDPOINT_URL"].rsplit(":", 1)[1])
    proxy = CuttableProxy(moto_port, free_port())
    return proxy, {"AWS_ENDPOINT_URL": f"http://127.0.0.1:{proxy.port}", RETRY_ENV: str(retry_s)}


def test_an_outage_of_the_store_mid_run_loses_nothing(s3, tmp_path):
    """The store cut for 20 s while the tree trains (the run reaches it through a proxy):
    the run waits it out, or stops in one line and the rerun finishes; no node fails, the
    root is trained once."""
    uri, job = f"{s3}/outage", toy_job_file(tmp_path)
    proxy, env = _behind_a_proxy(retry_s=60)
    first = ctxtree_process("run", str(job), "--run-dir", uri, extra_env=env)
    run = RunDir(uri)  # the test itself reaches the store directly
    _wait_for_root(run, first)
    proxy.cut()
    time.sleep(20)
    proxy.restore()
    _, err = first.communicate(timeout=900)
    assert first.returncode in (0, 75), err[-3000:]
    assert "storage unavailable" in err
    if first.returncode == 75:
        ours = [line for line in err.splitlines() if line.startswith("ctxtree:")]
        assert len(ours) == 1 and f"resume with: ctxtree run {job} --run-dir {uri}" in ours[0]
        again = ctxtree_process("run", str(job), "--run-dir", uri, extra_env=env)
        _, more = again.communicate(timeout=900)
        assert again.returncode == 0, more[-3000:]
        err += more
    tune_noise = [line for line in err.splitlines() if "ERROR" in line or "Traceback" in line]
    assert not tune_noise, tune_noise[:3]  # Tune's own lines about it are kept off the console
    proxy.cut()
    nodes = run.read_table("nodes.parquet").to_pandas().set_index("node_id")
    assert list(nodes.index) == ["0", "0.0", "0.1"] and (nodes.status == "done").all()
    assert err.count("node 0: training") == 1  # the root was not trained again


@pytest.mark.slow
def test_a_store_that_stays_away_stops_the_run_in_one_line_and_the_rerun_finishes(s3, tmp_path):
    uri, job = f"{s3}/away", toy_job_file(tmp_path)
    proxy, env = _behind_a_proxy(retry_s=5)
    first = ctxtree_process("run", str(job), "--run-dir", uri, extra_env=env)
    run = RunDir(uri)
    _wait_for_root(run, first)
    proxy.cut()  # and it stays away until the run has given up
    _, err = first.communicate(timeout=900)
    assert first.returncode == 75, err[-3000:]
    ours = [line for line in err.splitlines() if line.startswith("ctxtree:")]
    assert len(ours) == 1 and "storage unavailable" in ours[0], ours
    assert f"resume with: ctxtree run {job} --run-dir {uri}" in ours[0]
    assert "Traceback" not in err.split(ours[0])[1]  # nothing after the line
    tune_noise = [line for line in err.splitlines() if "ERROR" in line or "Traceback" in line]
    assert not tune_noise, tune_noise[:3]  # Tune's own lines about it are kept off the console
    stored = run.read_table("nodes.parquet").to_pandas().set_index("node_id")
    assert "failed" not in set(stored.status)  # the store's fault, not the nodes'
    proxy.restore()
    again = ctxtree_process("run", str(job), "--run-dir", uri, extra_env=env)
    _, more = again.communicate(timeout=900)
    proxy.cut()
    assert again.returncode == 0, more[-3000:]
    nodes = run.read_table("nodes.parquet").to_pandas().set_index("node_id")
    assert (nodes.status == "done").all() and len(nodes) == 3
    assert "node 0: training" not in more  # the root was not trained again
