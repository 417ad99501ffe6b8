"""The composite policy of a finished run: route each context to its leaf, act with its policy.

Example::

    from ctxtree.tree.composite import CompositePolicy

    policy = CompositePolicy.load("runs/demo-toy")
    actions = policy.act(obs_batch, context_batch)            # numpy in, numpy out, no Ray
    result = policy.act_with_leaves(obs_batch, context_batch)  # .actions, .leaves

Routing follows the paper for training contexts (each goes to the leaf whose cluster holds
it, matched on its observed context vector) and, for a context never seen in training,
descends the tree: at each split node the context is embedded with that node's own critic
(the same metric the run clustered with) and sent to the child with the nearest centroid.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import cast

import gymnasium as gym
import numpy as np

from ctxtree.envs.base import OBS
from ctxtree.envs.contexts import ContextSet
from ctxtree.models.f1 import F1Module
from ctxtree.training.policy import (
    GreedyPolicy,
    act_routed,
    load_f1,
    load_module,
    require_checkpoint,
)
from ctxtree.tree.node import NodeRecord, NodeStatus
from ctxtree.tree.routing import Router
from ctxtree.tree.store import TreeStore


@dataclass(frozen=True)
class ActResult:
    """Actions and the leaf each row was routed to."""

    actions: np.ndarray
    leaves: np.ndarray


class CompositePolicy:
    """Leaf policies of a cluster tree behind one batched, greedy ``act`` (a :class:`Policy`)."""

    def __init__(
        self,
        *,
        nodes: dict[str, NodeRecord],
        contexts: ContextSet,
        metric: str,
        obs_shape: tuple[int, ...],
        acting: dict[str, str] | None = None,
    ) -> None:
        self.nodes = nodes
        self.metric = metric
        self.obs_shape = obs_shape
        self.context_dim = contexts.observed.shape[1]
        self.children = {
            nid: sorted((n for n in nodes.values() if n.parent_id == nid), key=lambda n: n.node_id)
            for nid in nodes
        }
        self.root = next(n.node_id for n in nodes.values() if n.parent_id is None)
        leaves = [n for n in nodes.values() if not self.children[n.node_id]]
        self.router = Router.of_members(
            contexts=contexts,
            owner={c: leaf.node_id for leaf in leaves for c in leaf.members},
            unseen=self._descend,
        )
        self.acting = {
            leaf.node_id: (acting or {}).get(leaf.node_id) or leaf.trained_checkpoint()
            for leaf in leaves
        }
        """The checkpoint that acts for each leaf's contexts (its own, or the continued
        parent's for contexts a judged split gave back)."""
        self._policies: dict[str, GreedyPolicy] = {}
        self._modules: dict[str, F1Module] = {}

    @classmethod
    def load(cls, run_dir: str | Path) -> CompositePolicy:
        """Read a run directory (local path or URI); leaf policies load on first use.

        Pruned nodes (``tree.prune``) are not part of the composite.

        Raises:
            ValueError: when the run holds unfinished or failed nodes, or a node's
                checkpoint is missing.
            ConfigError: a checkpoint that differs from its recorded digest, or a run whose
                signature does not match (``CTXTREE_SIGNING_KEY``).
        """
        store = TreeStore(str(run_dir))
        state = store.read_tree()
        tree = {n.node_id: n for n in state.tree_nodes()}
        actors = {n.acts_with for n in tree.values() if n.acts_with}
        bad = [
            n.node_id
            for n in (*tree.values(), *(state.nodes[a] for a in actors))
            if n.status != NodeStatus.DONE
        ]
        if not tree or bad:
            raise ValueError(f"{run_dir}: the tree is not finished (nodes not done: {bad})")
        acting = {n.node_id: state.acting_checkpoint(n) for n in tree.values()}
        for node in tree.values():  # leaves act, inner nodes route unseen contexts
            require_checkpoint(node.trained_checkpoint())
            require_checkpoint(acting[node.node_id])
        store.verify(state, [*tree.values(), *(state.nodes[a] for a in actors)])
        first = load_module(tree[next(iter(tree))].checkpoint)
        return cls(
            nodes=tree,
            contexts=store.read_contexts(),
            metric=store.run.read_job().clustering.metric,
            obs_shape=tuple(cast(gym.spaces.Dict, first.observation_space)[OBS].shape or ()),
            acting=acting,
        )

    def policy(self, node_id: str) -> GreedyPolicy:
        """The greedy policy of one node (loaded once)."""
        if node_id not in self._policies:
            self._policies[node_id] = GreedyPolicy.load(self.acting[node_id])
        return self._policies[node_id]

    def _module(self, node_id: str) -> F1Module:
        if node_id not in self._modules:
            self._modules[node_id] = load_f1(self.nodes[node_id].checkpoint)
        return self._modules[node_id]

    def _descend(self, observed: np.ndarray, groups: np.ndarray | None) -> np.ndarray:
        """Leaves of unseen contexts: down the tree, one batched embedding per visited node."""
        out = np.empty(len(observed), dtype=object)
        frontier = [(self.root, np.arange(len(observed)))]
        while frontier:
            node, idx = frontier.pop()
            kids = self.children[node]
            if not kids:
                out[idx] = node
                continue
            emb = self._module(node).context_embeddings(observed[idx], metric=self.metric)
            centres = np.stack([np.asarray(k.centroid, dtype=np.float32) for k in kids])
            choice = ((emb[:, None, :] - centres[None]) ** 2).sum(-1).argmin(axis=1)
            frontier += [
                (k.node_id, idx[choice == j]) for j, k in enumerate(kids) if np.any(choice == j)
            ]
        return out

    def route(self, contexts: np.ndarray) -> np.ndarray:
        """Leaf id for each context vector (training contexts by membership, else descent)."""
        return self.router.route(contexts)

    def act(self, obs: np.ndarray, context: np.ndarray) -> np.ndarray:
        """Greedy actions for a batch of states and contexts, each from its leaf's policy."""
        return self.act_with_leaves(obs, context).actions

    def act_with_leaves(self, obs: np.ndarray, context: np.ndarray) -> ActResult:
        """Greedy actions and the leaf each row was routed to."""
        obs = np.asarray(obs, dtype=np.float32).reshape(-1, *self.obs_shape)
        context = np.asarray(context, dtype=np.float32).reshape(-1, self.context_dim)
        if len(obs) != len(context):
            raise ValueError(f"{len(obs)} observations but {len(context)} contexts")
        leaves = self.route(context)
        return ActResult(actions=act_routed(self.policy, obs, context, leaves), leaves=leaves)
