"""What the tree does next is read from the tree alone: which nodes train (largest first),
which splits are judged (only once every child is trained), which nodes expand (under prune,
only once the split that made them was judged and kept)."""

from __future__ import annotations

from ctxtree.tree.node import NodeRecord, NodeStatus
from ctxtree.tree.schedule import next_work, tree_finished
from ctxtree.tree.store import TreeState


def _node(node_id, *, status=NodeStatus.DONE, split=None, n=10, vs_parent=None) -> NodeRecord:
    parent = node_id.rpartition(".")[0] or None
    return NodeRecord(
        node_id,
        parent,
        node_id.count("."),
        "ppo",
        status=status,
        split=split,
        n_contexts=n,
        vs_parent=vs_parent,
    )


def _tree(*nodes: NodeRecord) -> TreeState:
    return TreeState(nodes={n.node_id: n for n in nodes})


def _ids(nodes: list[NodeRecord]) -> list[str]:
    return [n.node_id for n in nodes]


PENDING = NodeStatus.PENDING


def test_a_new_tree_trains_its_root_and_then_expands_it():
    assert _ids(next_work(_tree(_node("0", status=PENDING)), prune=True).train) == ["0"]
    assert _ids(next_work(_tree(_node("0")), prune=True).expand) == ["0"]


def test_pending_nodes_train_largest_first_and_not_twice():
    state = _tree(
        _node("0", split=True),
        _node("0.0", split=True, vs_parent=1.0),
        _node("0.1", split=False, vs_parent=1.0),
        _node("0.0.0", status=PENDING, n=3),
        _node("0.0.1", status=PENDING, n=7),
    )
    assert _ids(next_work(state, prune=True).train) == ["0.0.1", "0.0.0"]
    assert _ids(next_work(state, prune=True, busy={"0.0.1"}).train) == ["0.0.0"]


def test_a_node_expands_while_its_cousins_still_train_without_prune():
    state = _tree(
        _node("0", split=True),
        _node("0.0", status=PENDING, n=160),
        _node("0.1", n=40),
    )
    work = next_work(state, prune=False, busy={"0.0"})
    assert _ids(work.expand) == ["0.1"] and work.train == [] and work.judge == []


def test_under_prune_a_split_is_judged_once_all_its_children_are_trained():
    training = _tree(_node("0", split=True), _node("0.0", status=PENDING), _node("0.1"))
    work = next_work(training, prune=True, busy={"0.0"})
    assert work.judge == [] and work.expand == []  # 0.1 waits for its sibling
    trained = _tree(_node("0", split=True), _node("0.0"), _node("0.1"))
    work = next_work(trained, prune=True)
    assert _ids(work.judge) == ["0"] and work.expand == []
    assert next_work(trained, prune=True, busy={"0"}).judge == []  # being judged
    judged = _tree(_node("0", split=True), _node("0.0", vs_parent=1.0), _node("0.1", vs_parent=-1))
    work = next_work(judged, prune=True)
    assert work.judge == [] and _ids(work.expand) == ["0.0", "0.1"]


def test_an_undone_split_expands_nothing_and_the_tree_is_finished():
    state = _tree(
        _node("0", split=False),
        _node("0.0", status=NodeStatus.PRUNED, vs_parent=-1.0),
        _node("0.1", status=NodeStatus.PRUNED, vs_parent=0.1),
    )
    work = next_work(state, prune=True)
    assert work.train == work.judge == work.expand == []
    assert tree_finished(state, prune=True)


def test_a_failed_child_leaves_its_split_unjudged_and_its_siblings_expand():
    state = _tree(_node("0", split=True), _node("0.0", status=NodeStatus.FAILED), _node("0.1"))
    work = next_work(state, prune=True)
    assert work.judge == [] and _ids(work.expand) == ["0.1"]


def test_the_tree_is_finished_only_when_nothing_is_pending_or_undecided():
    assert not tree_finished(_tree(_node("0", status=PENDING)), prune=False)
    assert not tree_finished(_tree(_node("0")), prune=False)  # trained, not expanded
    assert tree_finished(_tree(_node("0", split=False)), prune=False)
