"""The cluster tree in Parquet: node records, their schema, and the tree's files in a run dir.

A tree's run directory (:class:`ctxtree.run_dir.RunDir`) holds:

- ``job.json``         the validated job, its resolved settings (ctxtree.provenance), their
  hash and the schema version;
- ``provenance.json``  where it ran: package versions, the code's commit, Python, OS, threads;
- ``contexts.parquet`` the context table (see ctxtree.envs.contexts);
- ``nodes.parquet``    one row per tree node (:data:`ctxtree.tree.node.NODE_SCHEMA`);
- ``members.parquet``  (node_id, context_id): which contexts each node trains on;
- ``embeddings.parquet`` (node_id, context_id, embedding, label): phi_c of each node's
  members from that node's own critic, and the child each member went to (null: no split);
- ``history.parquet``  (node_id, iteration, env_steps, return_mean, wall_s): training curves.

Each file is written atomically by the run directory, ``nodes.parquet`` after the side
tables it indexes (a kill between two writes leaves a readable tree); ``job.json`` is
written last.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
import pyarrow as pa

from ctxtree.config import ConfigError, JobConfig
from ctxtree.envs.contexts import ContextSet
from ctxtree.integrity import (
    MANIFEST_FILE,
    check_signature,
    manifest_signature,
    signing_key,
    verify_checkpoint,
)
from ctxtree.run_dir import RunDir
from ctxtree.storage_errors import storage_fault
from ctxtree.tree.node import (
    NODE_SCHEMA,
    NodeRecord,
    NodeRole,
    NodeStatus,
    Verdict,
    continuation_id,
)

MEMBERS_SCHEMA = pa.schema([("node_id", pa.string()), ("context_id", pa.int64())])
EMBEDDINGS_SCHEMA = pa.schema(
    [
        ("node_id", pa.string()),
        ("context_id", pa.int64()),
        ("embedding", pa.list_(pa.float32())),
        ("label", pa.int32()),
    ]
)
HISTORY_SCHEMA = pa.schema(
    [
        ("node_id", pa.string()),
        ("iteration", pa.int32()),
        ("env_steps", pa.int64()),
        ("return_mean", pa.float64()),
        ("wall_s", pa.float64()),
    ]
)


TREE_FILES = (
    "contexts.parquet",
    "members.parquet",
    "embeddings.parquet",
    "history.parquet",
    "nodes.parquet",
)
"""The files every stored tree has once its run is bound (written before ``job.json``)."""


@dataclass(frozen=True)
class NodeEmbeddings:
    """phi_c of one node's members from that node's critic, and the child each went to."""

    context_ids: np.ndarray
    vectors: np.ndarray
    labels: np.ndarray | None = None


@dataclass
class TreeState:
    """Everything a run has stored: nodes (with members), embeddings and curves."""

    nodes: dict[str, NodeRecord] = field(default_factory=dict)
    embeddings: dict[str, NodeEmbeddings] = field(default_factory=dict)
    history: list[dict[str, Any]] = field(default_factory=list)

    def children(self, node_id: str) -> list[NodeRecord]:
        """A node's children in the tree (pruned ones and continuations are not)."""
        return [n for n in self.tree_nodes() if n.parent_id == node_id]

    def tree_nodes(self) -> list[NodeRecord]:
        """The nodes of the tree: neither pruned nor continuations."""
        return [
            n
            for n in self.nodes.values()
            if n.status != NodeStatus.PRUNED and n.role == NodeRole.CLUSTER
        ]

    def leaves(self) -> list[NodeRecord]:
        """Nodes of the tree without children (pruned nodes are not in the tree)."""
        return [n for n in self.tree_nodes() if not self.children(n.node_id)]

    def continuation(self, node_id: str) -> NodeRecord | None:
        """The continuation of a node (its split's compute-matched alternative), if any: the
        one its split was judged against, else the first."""
        node = self.nodes.get(node_id)
        judged = node.judged_against if node is not None else None
        if judged is not None and judged != node_id:
            return self.nodes[judged]
        return self.nodes.get(continuation_id(node_id))

    def continuations(self, node_id: str) -> list[NodeRecord]:
        """Every continuation of a node (``tree.continuations``), the first first."""
        nodes = self.nodes.values()
        ours = [n for n in nodes if n.parent_id == node_id and n.role == NodeRole.CONTINUATION]
        return sorted(ours, key=lambda n: n.node_id)

    def acting_checkpoint(self, node: NodeRecord) -> str:
        """The checkpoint whose policy acts for a leaf's contexts: its own, or that of the
        node it acts with (:attr:`NodeRecord.acts_with`)."""
        actor = self.nodes[node.acts_with] if node.acts_with else node
        return actor.trained_checkpoint()

    def pruned(self) -> list[NodeRecord]:
        return [n for n in self.nodes.values() if n.status == NodeStatus.PRUNED]

    def pending(self) -> list[NodeRecord]:
        return [n for n in self.nodes.values() if n.status == NodeStatus.PENDING]


class OpenedTree(NamedTuple):
    """A run's tree as a start found it: resumed from the store, or new."""

    state: TreeState
    resumed: bool


class TreeStore:
    """The cluster tree of one run directory: its contexts, nodes, members, embeddings, curves."""

    def __init__(self, run_dir: str | RunDir) -> None:
        self.run = run_dir if isinstance(run_dir, RunDir) else RunDir(run_dir)
        self.uri = self.run.uri

    def start_or_resume(self, job: JobConfig, contexts: ContextSet, first: TreeState) -> OpenedTree:
        """The stored tree of a run of ``job``, or ``first`` stored as a new run's tree.

        The job binding is written after the contexts and the tree (:meth:`RunDir.bind`).
        """

        def start() -> None:
            self.write_contexts(contexts, job.name)
            self.write_tree(first)

        resumed = self.run.bind(job, start=start)
        if resumed:
            missing = [name for name in TREE_FILES if not self.run.exists(name)]
            if missing:
                raise ConfigError(
                    "--run-dir",
                    self.uri,
                    f"is bound to job {job.name!r} but its tree files are missing "
                    f"({', '.join(missing)}): a partial copy or sync? Restore them or use a "
                    "new run directory",
                )
        return OpenedTree(self.read_tree() if resumed else first, resumed)

    def write_tree_or_fault(self, state: TreeState, *, what: str) -> Exception | None:
        """:meth:`write_tree`; a full or unreachable storage is returned (``what`` was being
        written: the last write stays), any other error raised."""
        try:
            self.write_tree(state)
        except OSError as err:
            fault = storage_fault(err)
            if fault is None:
                raise
            return type(fault)(f"writing {what}: {fault}")
        return None

    def write_contexts(self, contexts: ContextSet, job_name: str) -> None:
        self.run.write_table(
            "contexts.parquet", contexts.to_arrow(metadata={"ctxtree.job": job_name})
        )

    def read_contexts(self) -> ContextSet:
        return ContextSet.from_arrow(self.run.read_table("contexts.parquet"))

    def write_tree(self, state: TreeState) -> None:
        """Write members, embeddings, history and then nodes (each file atomically).

        ``nodes.parquet`` goes last: a kill between two writes leaves the previous nodes
        with newer side tables, whose rows for nodes not yet stored :meth:`read_tree` ignores.
        """
        nodes = list(state.nodes.values())
        self.run.write_table("members.parquet", _members_table(nodes))
        self.run.write_table("embeddings.parquet", _embeddings_table(state.embeddings))
        self.run.write_table(
            "history.parquet", pa.Table.from_pylist(state.history, schema=HISTORY_SCHEMA)
        )
        rows = {c: [getattr(n, c) for n in nodes] for c in NODE_SCHEMA.names}
        for column in ("status", "role", "split_verdict"):  # enums as their values
            rows[column] = [None if v is None else str(v) for v in rows[column]]
        rows["checkpoint"] = [self._stored_location(c) for c in rows["checkpoint"]]
        self.run.write_table("nodes.parquet", pa.table(rows, schema=NODE_SCHEMA))
        key = signing_key()
        if key is not None:
            entries = zip(
                rows["node_id"], rows["checkpoint"], rows["checkpoint_sha256"], strict=True
            )
            self.run.write_json(MANIFEST_FILE, {"hmac_sha256": manifest_signature(entries, key)})

    def verify(self, state: TreeState, nodes: list[NodeRecord]) -> None:
        """Before loading ``nodes``' checkpoints: the run's signature (with a signing key)
        and each checkpoint's recorded digest (:mod:`ctxtree.integrity`).

        Raises:
            ConfigError: one line naming what does not match.
        """
        entries = [
            (n.node_id, self._stored_location(n.checkpoint), n.checkpoint_sha256)
            for n in state.nodes.values()
        ]
        manifest = self.run.read_json(MANIFEST_FILE) if self.run.exists(MANIFEST_FILE) else None
        check_signature(entries, manifest, run=self.uri)
        for node in nodes:
            verify_checkpoint(
                node.trained_checkpoint(), node.checkpoint_sha256, node_id=node.node_id
            )

    def _stored_location(self, location: str | None) -> str | None:
        """A checkpoint inside the run directory is stored relative to it, one inside a
        sibling (a comparison cell's baselines train in its tree's experiment) relative to
        their parent, as ``../<sibling>/...``, so that the run (or the experiment) can be
        moved or copied, to another disk or bucket; one elsewhere as it is."""
        if location is None:
            return None
        inside, parent = self.run.location + "/", self._parent_location()
        if location.startswith(inside):
            return location[len(inside) :]
        if parent is not None and location.startswith(parent + "/"):
            return "../" + location[len(parent) + 1 :]
        return location

    def _location(self, stored: str | None) -> str | None:
        """Inverse of :meth:`_stored_location` (absolute paths and URIs of older runs too)."""
        if stored is None or "://" in stored or stored.startswith("/"):
            return stored
        parent = self._parent_location()
        if stored.startswith("../") and parent is not None:
            return f"{parent}/{stored[3:]}"
        return f"{self.run.location}/{stored}"

    def _parent_location(self) -> str | None:
        """The location of the directory that holds the run directory (None at the top of
        a disk or bucket)."""
        parent = self.run.location.rpartition("/")[0]
        return None if not parent or parent.endswith(":/") else parent

    def has_tree(self) -> bool:
        return self.run.exists("nodes.parquet")

    def read_nodes(self) -> TreeState:
        """The stored nodes with their members, without embeddings and curves (what a trial
        needs to plan its node; empty when nothing is stored yet)."""
        if not self.has_tree():
            return TreeState()
        state = TreeState()
        for row in self.run.read_table("nodes.parquet").to_pylist():
            row["status"] = NodeStatus(row["status"])
            row["role"] = NodeRole(row.get("role") or NodeRole.CLUSTER)
            verdict = row.get("split_verdict")
            row["split_verdict"] = None if verdict is None else Verdict(verdict)
            row["start_steps"] = row.get("start_steps") or 0
            row["checkpoint"] = self._location(row["checkpoint"])
            state.nodes[row["node_id"]] = NodeRecord(**row)
        for node_id, ids in _members_of(self.run.read_table("members.parquet")).items():
            if node_id in state.nodes:
                state.nodes[node_id].members = ids
        return state

    def read_tree(self) -> TreeState:
        """The stored tree (empty when nothing is stored yet).

        Side-table rows of nodes that ``nodes.parquet`` does not hold yet are left out
        (a write interrupted before its last file, see :meth:`write_tree`).
        """
        state = self.read_nodes()
        if not state.nodes:
            return state
        embeddings = _embeddings_from_table(self.run.read_table("embeddings.parquet"))
        state.embeddings = {k: v for k, v in embeddings.items() if k in state.nodes}
        history = self.run.read_table("history.parquet").to_pylist()
        state.history = [h for h in history if h["node_id"] in state.nodes]
        return state


def _members_table(nodes: list[NodeRecord]) -> pa.Table:
    """(node_id, context_id) rows of every node's members, built from arrays."""
    sizes = [len(n.members) for n in nodes]
    ids = [np.asarray(n.members, dtype=np.int64) for n in nodes]
    return pa.table(
        {
            "node_id": pa.array(np.repeat([n.node_id for n in nodes], sizes), pa.string()),
            "context_id": pa.array(np.concatenate(ids) if ids else [], pa.int64()),
        },
        schema=MEMBERS_SCHEMA,
    )


def _members_of(table: pa.Table) -> dict[str, list[int]]:
    """Inverse of :func:`_members_table`: each node's members in their stored order."""
    node_ids = table["node_id"].to_numpy(zero_copy_only=False)
    cids = table["context_id"].to_numpy()
    names, first, inverse = np.unique(node_ids, return_index=True, return_inverse=True)
    order = np.argsort(inverse, kind="stable")
    bounds = np.cumsum(np.bincount(inverse, minlength=len(names)))[:-1]
    groups = np.split(cids[order], bounds)
    return {str(names[i]): groups[i].tolist() for i in np.argsort(first)}


def _embeddings_table(embeddings: dict[str, NodeEmbeddings]) -> pa.Table:
    """Columnar ``embeddings.parquet`` (built from arrays: 100k rows in milliseconds)."""
    if not embeddings:
        return EMBEDDINGS_SCHEMA.empty_table()
    parts = list(embeddings.items())
    vectors = np.concatenate([e.vectors.astype(np.float32) for _, e in parts])
    q = vectors.shape[1]
    offsets = pa.array(np.arange(0, len(vectors) * q + 1, q, dtype=np.int32))
    labels = [np.full(len(e.context_ids), -1) if e.labels is None else e.labels for _, e in parts]
    label_arr = np.concatenate(labels).astype(np.int32)
    return pa.table(
        {
            "node_id": pa.array(np.concatenate([[nid] * len(e.context_ids) for nid, e in parts])),
            "context_id": pa.array(np.concatenate([e.context_ids for _, e in parts]), pa.int64()),
            "embedding": pa.ListArray.from_arrays(offsets, pa.array(vectors.reshape(-1))),
            "label": pa.array(label_arr, pa.int32(), mask=label_arr < 0),
        },
        schema=EMBEDDINGS_SCHEMA,
    )


def _embeddings_from_table(table: pa.Table) -> dict[str, NodeEmbeddings]:
    """Inverse of :func:`_embeddings_table`."""
    if table.num_rows == 0:
        return {}
    node_ids = np.asarray(table["node_id"].to_numpy(zero_copy_only=False))
    cids = table["context_id"].to_numpy()
    emb = table["embedding"].combine_chunks()
    q = len(emb[0]) if len(emb) else 0
    vectors = emb.flatten().to_numpy().reshape(len(emb), q)
    labels = table["label"].to_numpy(zero_copy_only=False)
    out = {}
    for nid in dict.fromkeys(node_ids.tolist()):
        rows = node_ids == nid
        lab = labels[rows]
        out[nid] = NodeEmbeddings(
            context_ids=cids[rows],
            vectors=vectors[rows],
            labels=None if np.isnan(lab.astype(float)).all() else lab.astype(np.int64),
        )
    return out
