"""The composite policy of a finished run: route each context to its leaf, act with its policy.

Example::

    from ctxtree.tree.composite import CompositePolicy

    policy = CompositePolicy.load("runs/demo-toy")
    actions, leaves = policy.act(obs_batch, context_batch)   # numpy in, numpy out, no Ray

Routing follows the paper for training contexts (each goes to the leaf whose cluster holds
it, matched on its observed context vector) and, for a context never seen in training,
descends the tree: at each split node the context is embedded with that node's own critic
(the same metric the run clustered with) and sent to the child with the nearest centroid.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ctxtree.config import JobConfig
from ctxtree.training.policy import GreedyPolicy, load_module
from ctxtree.tree.store import NodeRecord, TreeStore


@dataclass(frozen=True)
class ActResult:
    """Actions and the leaf each row was routed to."""

    actions: np.ndarray
    leaves: np.ndarray


class CompositePolicy:
    """Leaf policies of a cluster tree behind one batched, greedy ``act``."""

    def __init__(
        self,
        *,
        nodes: dict[str, NodeRecord],
        known: dict[bytes, str],
        metric: str,
        obs_shape: tuple[int, ...],
        context_dim: int,
    ) -> None:
        self.nodes = nodes
        self.known = known
        self.metric = metric
        self.obs_shape = obs_shape
        self.context_dim = context_dim
        self.children = {
            nid: sorted((n for n in nodes.values() if n.parent_id == nid), key=lambda n: n.node_id)
            for nid in nodes
        }
        self.root = next(n.node_id for n in nodes.values() if n.parent_id is None)
        self._policies: dict[str, GreedyPolicy] = {}
        self._modules: dict[str, object] = {}

    @classmethod
    def load(cls, run_dir: str | Path) -> CompositePolicy:
        """Read a run directory (local path or URI); leaf policies load on first use.

        Raises:
            ValueError: when the run holds unfinished or failed nodes.
        """
        store = TreeStore(str(run_dir))
        state = store.read_tree()
        bad = [n.node_id for n in state.nodes.values() if n.status != "done"]
        if not state.nodes or bad:
            raise ValueError(f"{run_dir}: the tree is not finished (nodes not done: {bad})")
        job = JobConfig.model_validate(store.read_json("job.json")["job"])
        contexts = store.read_contexts()
        row_of = {int(c): i for i, c in enumerate(contexts.ids)}
        known = {
            contexts.observed[row_of[c]].tobytes(): leaf.node_id
            for leaf in state.leaves()
            for c in leaf.members
        }
        first = load_module(state.nodes[next(iter(state.nodes))].checkpoint)
        obs_shape = tuple(first.observation_space["obs"].shape)
        return cls(
            nodes=state.nodes,
            known=known,
            metric=job.clustering.metric,
            obs_shape=obs_shape,
            context_dim=contexts.observed.shape[1],
        )

    def policy(self, node_id: str) -> GreedyPolicy:
        """The greedy policy of one node (loaded once)."""
        if node_id not in self._policies:
            self._policies[node_id] = GreedyPolicy.load(self.nodes[node_id].checkpoint)
        return self._policies[node_id]

    def _module(self, node_id: str):
        if node_id not in self._modules:
            self._modules[node_id] = load_module(self.nodes[node_id].checkpoint)
        return self._modules[node_id]

    def _descend(self, contexts: np.ndarray, rows: np.ndarray, out: np.ndarray) -> None:
        """Route ``contexts[rows]`` down the tree, one batched embedding per visited node."""
        frontier = [(self.root, rows)]
        while frontier:
            node, idx = frontier.pop()
            kids = self.children[node]
            if not kids:
                out[idx] = node
                continue
            emb = self._module(node).context_embeddings(contexts[idx], metric=self.metric)
            centres = np.stack([np.asarray(k.centroid, dtype=np.float32) for k in kids])
            choice = ((emb[:, None, :] - centres[None]) ** 2).sum(-1).argmin(axis=1)
            frontier += [
                (k.node_id, idx[choice == j]) for j, k in enumerate(kids) if np.any(choice == j)
            ]

    def route(self, contexts: np.ndarray) -> np.ndarray:
        """Leaf id for each context vector (training contexts by membership, else descent)."""
        contexts = np.asarray(contexts, dtype=np.float32).reshape(-1, self.context_dim)
        out = np.empty(len(contexts), dtype=object)
        unknown = []
        for i, c in enumerate(contexts):
            leaf = self.known.get(c.tobytes())
            if leaf is None:
                unknown.append(i)
            else:
                out[i] = leaf
        if unknown:
            self._descend(contexts, np.array(unknown), out)
        return out

    def act(self, obs: np.ndarray, context: np.ndarray) -> ActResult:
        """Greedy actions for a batch of states and contexts, each from its leaf's policy."""
        obs = np.asarray(obs, dtype=np.float32).reshape(-1, *self.obs_shape)
        context = np.asarray(context, dtype=np.float32).reshape(-1, self.context_dim)
        if len(obs) != len(context):
            raise ValueError(f"{len(obs)} observations but {len(context)} contexts")
        leaves = self.route(context)
        actions: np.ndarray | None = None
        for leaf in dict.fromkeys(leaves.tolist()):
            rows = leaves == leaf
            part = self.policy(leaf).act(obs[rows], context[rows])
            if actions is None:
                actions = np.zeros((len(obs), *part.shape[1:]), dtype=part.dtype)
            actions[rows] = part
        return ActResult(actions=actions if actions is not None else np.zeros(0), leaves=leaves)
