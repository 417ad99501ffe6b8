"""A node's lifecycle: the status changes it may make, its structured verdict, and the
Parquet schema derived from its record."""

from __future__ import annotations

from dataclasses import fields

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from ctxtree.tree.node import (
    NODE_SCHEMA,
    TRANSITIONS,
    IllegalTransition,
    NodeRecord,
    NodeRole,
    NodeStatus,
    Verdict,
)
from ctxtree.tree.store import TreeState, TreeStore

ALLOWED = {(a, b) for a, targets in TRANSITIONS.items() for b in targets}


@pytest.mark.parametrize("start", list(NodeStatus))
@pytest.mark.parametrize("end", list(NodeStatus))
def test_only_the_listed_status_changes_are_made(start, end):
    node = NodeRecord("0.1", "0", 1, "ppo", status=start)
    if (start, end) in ALLOWED:
        node.move_to(end)
        assert node.status == end
    else:
        with pytest.raises(IllegalTransition, match=f"node 0.1: {start} -> {end}"):
            node.move_to(end)
        assert node.status == start


def test_the_lifecycle_is_pending_done_then_trained_on_or_pruned():
    assert {
        (NodeStatus.PENDING, NodeStatus.DONE),
        (NodeStatus.PENDING, NodeStatus.FAILED),
        (NodeStatus.DONE, NodeStatus.PENDING),
        (NodeStatus.DONE, NodeStatus.PRUNED),
    } == ALLOWED


def test_the_schema_is_the_record_without_its_members():
    stored = [f.name for f in fields(NodeRecord) if f.name != "members"]
    assert NODE_SCHEMA.names == stored
    assert NODE_SCHEMA.field("depth").type == pa.int32()
    assert NODE_SCHEMA.field("env_steps").type == pa.int64()
    assert NODE_SCHEMA.field("centroid").type == pa.list_(pa.float32())
    assert NODE_SCHEMA.field("split_verdict").type == pa.string()


def test_a_verdict_is_stored_apart_from_the_rules_reason(tmp_path):
    root = NodeRecord("0", None, 0, "ppo", NodeStatus.DONE, 4, members=[0, 1, 2, 3])
    root.split, root.split_reason = False, "root is always a candidate: K=2"
    root.split_verdict, root.verdict_reason = Verdict.UNDONE, "net gain -3 [-5, -1]"
    kid = NodeRecord("0.1", "0", 1, "ppo", NodeStatus.DONE, 2, members=[1, 3])
    kid.split, kid.acts_with = False, "0.c"
    cont = NodeRecord("0.c", "0", 1, "ppo", role=NodeRole.CONTINUATION, members=[0, 1, 2, 3])
    store = TreeStore(str(tmp_path / "run"))
    store.write_tree(TreeState(nodes={"0": root, "0.1": kid, "0.c": cont}))
    back = store.read_tree().nodes
    assert back["0"].split_verdict is Verdict.UNDONE
    assert back["0"].split_reason == "root is always a candidate: K=2"  # never amended
    assert back["0"].decision() == (
        "split undone, net gain -3 [-5, -1]; was: root is always a candidate: K=2"
    )
    assert back["0.1"].decision() == "undone: its contexts go to node 0.c"
    assert back["0.c"].decision() == "the continuation of node 0 (its split's alternative)"
    assert back["0.1"].split_verdict is None
    table = pq.read_table(tmp_path / "run" / "nodes.parquet")
    assert table.schema.equals(NODE_SCHEMA, check_metadata=False)
