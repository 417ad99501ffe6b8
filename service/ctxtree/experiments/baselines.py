"""The methods a comparison trains and evaluates, each as policies behind one router.

- ``algo1``: Algorithm 1's tree (:mod:`ctxtree.tree.driver`), routed by :class:`CompositePolicy`.
- ``base``: one F0 policy on all contexts (pi_base).
- ``direct``: K-means on the raw contexts, same K choice as Algorithm 1, one F0 policy per
  cluster (pi_direct-cluster); unseen contexts go to the nearest centroid.
- ``oracle``: one F0 policy per declared true group (the ceiling of any clustering).
- ``base_fair``: pi_base given Algorithm 1's total env steps (root included).

The baselines are flat "trees" of depth-0 nodes in their own run directory, trained side by
side as trials of one Tuner, each with the same per-policy budget as Algorithm 1's nodes,
with F0 critics (``experiment.baseline_architecture: f1`` gives them Algorithm 1's F1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ctxtree.config import JobConfig
from ctxtree.envs.contexts import ContextSet
from ctxtree.training.policy import GreedyPolicy
from ctxtree.tree.clustering import direct_partition
from ctxtree.tree.composite import CompositePolicy
from ctxtree.tree.driver import log, train_level
from ctxtree.tree.store import NodeRecord, TreeState, TreeStore
from ctxtree.tree.trial import node_budget

BASELINES = ("base_fair", "base", "direct", "oracle")  # base_fair first: the longest trial


def _node(node_id: str, job: JobConfig, members: np.ndarray, **extra) -> NodeRecord:
    return NodeRecord(
        node_id=node_id,
        parent_id=None,
        depth=0,
        algorithm=job.training.algorithm,
        n_contexts=len(members),
        members=[int(c) for c in members],
        **extra,
    )


def _direct_nodes(job: JobConfig, contexts: ContextSet) -> list[NodeRecord]:
    standardize = job.experiment is not None and job.experiment.standardize_direct
    part = direct_partition(
        contexts.observed,
        job.clustering,
        min_size=job.tree.min_cluster_size,
        standardize=standardize,
    )
    if part is None:  # no admissible partition: direct clustering keeps one cluster
        return [_node("direct.0", job, contexts.ids, split_reason="no admissible partition")]
    return [
        _node(
            f"direct.{j}",
            job,
            contexts.ids[part.labels == j],
            centroid=part.centroids[j].astype(np.float32).tolist(),
            k=part.k,
            k_silhouette=part.silhouette,
        )
        for j in range(part.k)
    ]


def baseline_nodes(*, job: JobConfig, contexts: ContextSet, methods: list[str]) -> list[NodeRecord]:
    """The baseline policies of ``methods`` as depth-0 nodes (base_fair first)."""
    nodes: list[NodeRecord] = []
    for method in BASELINES:
        if method not in methods:
            continue
        if method in ("base", "base_fair"):
            nodes.append(_node(method, job, contexts.ids))
        elif method == "direct":
            nodes += _direct_nodes(job, contexts)
        else:
            labels = list(dict.fromkeys(contexts.groups.tolist()))
            nodes += [
                _node(f"oracle.{i}", job, contexts.ids[contexts.groups == g])
                for i, g in enumerate(labels)
            ]
    return nodes


def train_baselines(
    *, job: JobConfig, contexts: ContextSet, run_dir: str, methods: list[str], fair_steps: int
) -> TreeState:
    """Train (or resume) the baseline policies of one cell; ``fair_steps`` is base_fair's."""
    store = TreeStore(run_dir)
    resumed = store.check_job(job)
    if resumed:
        state = store.read_tree()
    else:
        nodes = baseline_nodes(job=job, contexts=contexts, methods=methods)
        state = TreeState(nodes={n.node_id: n for n in nodes})
        store.write_job(job)
        store.write_contexts(contexts, job.name)
        store.write_tree(state)
    pending = state.pending()
    architecture = job.experiment.baseline_architecture if job.experiment else "f0"
    if pending:
        plan = {
            n.node_id: {
                "context_ids": n.members,
                "parent_checkpoint": None,
                "architecture": architecture,
                "env_steps": fair_steps
                if n.node_id == "base_fair"
                else node_budget(job, n.n_contexts),
            }
            for n in pending
        }
        log(f"baselines: {', '.join(n.node_id for n in pending)}")
        train_level(job, store, contexts, pending, state, plan=plan)
        store.write_tree(state)
    return state


@dataclass
class MethodPolicy:
    """One method's policies behind one router: which policy acts for which context.

    ``clusters`` maps each policy key to the training contexts it owns (the paper's G_k);
    ``env_steps`` and ``wall_s`` sum over every policy the method trained (the tree's inner
    nodes included), ``wall_s`` in trial seconds (parallel trials both count).
    """

    name: str
    clusters: dict[str, np.ndarray]
    checkpoints: dict[str, str]
    env_steps: int
    wall_s: float
    _router: object

    def route(self, contexts: ContextSet) -> np.ndarray:
        """The policy key of each context (training contexts by membership, else the rule)."""
        return self._router(contexts)

    def policy(self, key: str) -> GreedyPolicy:
        """The greedy policy behind ``key``."""
        return GreedyPolicy.load(self.checkpoints[key])


def load_algo1(run_dir: str) -> MethodPolicy:
    """Algorithm 1's composite policy of a finished tree."""
    composite = CompositePolicy.load(run_dir)
    leaves = [n for n in composite.nodes.values() if not composite.children[n.node_id]]
    return MethodPolicy(
        name="algo1",
        clusters={n.node_id: np.asarray(n.members) for n in leaves},
        checkpoints={n.node_id: n.checkpoint for n in leaves},
        env_steps=sum(n.env_steps for n in composite.nodes.values()),
        wall_s=sum(n.wall_s for n in composite.nodes.values()),
        _router=lambda c: composite.route(c.observed),
    )


def load_baseline(method: str, run_dir: str) -> MethodPolicy:
    """A baseline method (base, base_fair, direct, oracle) of a finished baselines dir."""
    store = TreeStore(run_dir)
    state = store.read_tree()
    nodes = [n for k, n in state.nodes.items() if k == method or k.startswith(f"{method}.")]
    bad = [n.node_id for n in nodes if n.status != "done"]
    if not nodes or bad:
        raise ValueError(f"{run_dir}: {method} is not trained (nodes not done: {bad})")
    job = JobConfig.model_validate(store.read_json("job.json")["job"])
    router = _router(method, nodes, store.read_contexts(), job)
    return MethodPolicy(
        name=method,
        clusters={n.node_id: np.asarray(n.members) for n in nodes},
        checkpoints={n.node_id: n.checkpoint for n in nodes},
        env_steps=sum(n.env_steps for n in nodes),
        wall_s=sum(n.wall_s for n in nodes),
        _router=router,
    )


def _router(method: str, nodes: list[NodeRecord], train: ContextSet, job: JobConfig):
    """Training contexts go to the policy that owns them; unseen ones by the method's rule."""
    owner = {int(c): n.node_id for n in nodes for c in n.members}
    known = {train.observed[i].tobytes(): owner[int(c)] for i, c in enumerate(train.ids)}
    if method == "oracle":
        group_of = dict(zip(train.ids.tolist(), train.groups.tolist(), strict=True))
        by_group = {group_of[n.members[0]]: n.node_id for n in nodes}

        def unseen(c: ContextSet) -> np.ndarray:
            return np.array([by_group[g] for g in c.groups], dtype=object)
    elif method == "direct" and nodes[0].centroid is not None:
        x = train.observed.astype(np.float64)
        standardize = job.experiment is not None and job.experiment.standardize_direct
        mean = x.mean(axis=0) if standardize else 0.0
        std = np.maximum(x.std(axis=0), 1e-12) if standardize else 1.0
        centres = np.array([n.centroid for n in nodes], dtype=np.float64)

        def unseen(c: ContextSet) -> np.ndarray:
            z = (c.observed.astype(np.float64) - mean) / std
            nearest = ((z[:, None, :] - centres[None]) ** 2).sum(-1).argmin(axis=1)
            return np.array([nodes[j].node_id for j in nearest], dtype=object)
    else:

        def unseen(c: ContextSet) -> np.ndarray:
            return np.full(len(c), nodes[0].node_id, dtype=object)

    def route(c: ContextSet) -> np.ndarray:
        out = unseen(c)
        for i, vec in enumerate(c.observed):
            out[i] = known.get(vec.tobytes(), out[i])
        return out

    return route
