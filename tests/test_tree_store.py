"""The Parquet tree store: round trips, atomic files, schema metadata, refusing other jobs."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from ctxtree.config import ConfigError
from ctxtree.job import load_job
from ctxtree.run_dir import RunDir
from ctxtree.tree.node import NodeRecord, NodeStatus
from ctxtree.tree.store import NodeEmbeddings, TreeState, TreeStore

from conftest import JOBS


def _state() -> TreeState:
    root = NodeRecord("0", None, 0, "ppo", "done", 4, members=[0, 1, 2, 3], split=True, k=2)
    kid = NodeRecord("0.0", "0", 1, "ppo", n_contexts=2, members=[0, 2], centroid=[0.5, 1.0])
    emb = NodeEmbeddings(
        np.arange(4), np.arange(12, dtype=np.float32).reshape(4, 3), np.array([0, 1, 0, 1])
    )
    return TreeState(
        nodes={"0": root, "0.0": kid},
        embeddings={"0": emb},
        history=[
            {"node_id": "0", "iteration": 1, "env_steps": 10, "return_mean": 1.5, "wall_s": 0.1}
        ],
    )


def test_round_trip(tmp_path):
    store = TreeStore(str(tmp_path / "run"))
    store.write_tree(_state())
    back = store.read_tree()
    assert back.nodes["0.0"].members == [0, 2] and back.nodes["0.0"].centroid == [0.5, 1.0]
    assert back.nodes["0"].split and back.nodes["0"].k == 2
    np.testing.assert_array_equal(back.embeddings["0"].vectors, _state().embeddings["0"].vectors)
    assert back.embeddings["0"].labels.tolist() == [0, 1, 0, 1]
    assert back.history[0]["return_mean"] == 1.5
    assert [n.node_id for n in back.leaves()] == ["0.0"]
    meta = pq.read_schema(tmp_path / "run" / "nodes.parquet").metadata
    assert meta[b"ctxtree.schema_version"] == b"1"
    assert not list((tmp_path / "run").glob(".*tmp"))


@pytest.mark.parametrize("files_written", [0, 1, 2, 3])
def test_a_write_killed_between_its_files_leaves_the_previous_tree(tmp_path, files_written):
    """A kill after ``files_written`` of write_tree's four files: the old nodes, consistent."""
    store = TreeStore(str(tmp_path / "run"))
    old = _state()
    store.write_tree(old)
    new = _state()
    new.nodes["0.0"].status = NodeStatus.DONE
    new.nodes["0.0.0"] = NodeRecord("0.0.0", "0.0", 2, "ppo", n_contexts=1, members=[0])
    new.embeddings["0.0"] = NodeEmbeddings(np.array([0, 2]), np.ones((2, 3), np.float32))
    new.history.append(
        {"node_id": "0.0.0", "iteration": 1, "env_steps": 5, "return_mean": 0.0, "wall_s": 0.1}
    )
    real_write = store.run.write_table
    written = []

    def killed_write(name, table):
        if len(written) == files_written:
            raise KeyboardInterrupt("SIGKILL stand-in")
        written.append(name)
        real_write(name, table)

    store.run.write_table = killed_write
    with pytest.raises(KeyboardInterrupt):
        store.write_tree(new)
    assert "nodes.parquet" not in written
    back = TreeStore(str(tmp_path / "run")).read_tree()
    assert set(back.nodes) == {"0", "0.0"}
    assert back.nodes["0.0"].members == [0, 2] and back.nodes["0.0"].status == NodeStatus.PENDING
    assert set(back.embeddings) <= set(back.nodes)
    assert {h["node_id"] for h in back.history} <= set(back.nodes)


def test_uri_form_works(tmp_path):
    store = TreeStore((tmp_path / "u").as_uri())
    store.write_tree(_state())
    assert set(TreeStore(str(tmp_path / "u")).read_tree().nodes) == {"0", "0.0"}


def test_a_run_dir_is_bound_to_its_job(tmp_path):
    job = load_job(JOBS / "demo-toy.yaml")
    run = RunDir(tmp_path / "run")
    assert run.check_job(job) is False
    assert run.bind(job, start=lambda: None) is False
    assert run.check_job(job) is True
    assert run.bind(job, start=lambda: pytest.fail("a bound run is not started again"))
    other = job.model_copy(update={"name": "other"})
    with pytest.raises(ConfigError, match="config hash"):
        run.check_job(other)
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "file.txt").write_text("x")
    with pytest.raises(ConfigError, match=r"no job\.json"):
        RunDir(tmp_path / "junk").check_job(job)
    assert (tmp_path / "junk" / "file.txt").read_text() == "x"


def test_what_an_interrupted_start_left_is_replaced_not_resumed(tmp_path):
    job = load_job(JOBS / "demo-toy.yaml")
    run = RunDir(tmp_path / "run")
    run.write_table("contexts.parquet", pa.table({"x": [1]}))
    (tmp_path / "run" / ".nodes.parquet.abc.tmp").write_bytes(b"half")
    assert run.check_job(job) is False
    assert run.bind(job, start=lambda: run.write_json("marker.json", {})) is False
    assert sorted(run.entries()) == ["job.json", "marker.json", "provenance.json"]
