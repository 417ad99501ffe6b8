"""The methods a comparison trains and evaluates, each as policies behind one router.

- ``algo1``: Algorithm 1's tree (:mod:`ctxtree.tree.driver`), routed by :class:`CompositePolicy`.
- ``base``: one policy on all contexts (pi_base).
- ``direct``: K-means on the raw contexts, same K choice as Algorithm 1, one policy per
  cluster (pi_direct-cluster); unseen contexts go to the nearest centroid.
- ``oracle``: one policy per declared true group (the ceiling of any clustering).
- ``base_fair``: pi_base given Algorithm 1's total env steps (root included).

Each baseline is trained once per critic of ``experiment.baseline_architecture`` (F0 as the
paper, F1 as Algorithm 1; see :mod:`ctxtree.experiments.methods` for the names). The
baselines are flat "trees" of depth-0 nodes in their own run directory, trained as trials of
the tree's experiment beside its nodes (:mod:`ctxtree.experiments.baseline_trials`), or of one
Tuner in a comparison without a tree, each with the same per-policy budget as Algorithm 1's
nodes. Where
the tree's children start from their parent (``tree.init`` continue or parent), the F1
cluster baselines (direct, oracle) start from the tree's root the same way (:class:`TreeStart`),
so that ``algo1`` against ``oracle-f1`` still compares clusterings alone; the F0 ones, whose
critic the root does not have, start from scratch as in the paper.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Literal

import numpy as np

from ctxtree.config import JobConfig
from ctxtree.envs.contexts import ContextSet
from ctxtree.experiments.methods import MethodName
from ctxtree.training.policy import GreedyPolicy, act_routed
from ctxtree.tree.clustering import ContextScaling, direct_partition
from ctxtree.tree.composite import CompositePolicy
from ctxtree.tree.node import NodeRecord, NodeStatus
from ctxtree.tree.routing import ByGroup, NearestCentroid, Router, Single, UnseenRule
from ctxtree.tree.store import TreeState, TreeStore
from ctxtree.tree.trial import TrialPlan, node_budget, plan_trial
from ctxtree.tree.tuners import train_policies

BASELINES = ("base_fair", "base", "direct", "oracle")  # base_fair first: the longest trial
CLUSTER_BASELINES = ("direct", "oracle")


@dataclass(frozen=True)
class TreeStart:
    """Where Algorithm 1's children started from: its root's checkpoint, its env steps and
    how (``tree.init``), for the F1 cluster baselines to start the same way."""

    init: Literal["parent", "continue"]
    checkpoint: str
    env_steps: int


def tree_start(job: JobConfig, algo1_dir: str) -> TreeStart | None:
    """How the tree in ``algo1_dir`` started its children; None for children from scratch."""
    if job.tree.init == "scratch":
        return None
    root = TreeStore(algo1_dir).read_tree().nodes["0"]
    return TreeStart(
        init=job.tree.init,
        checkpoint=root.trained_checkpoint(),
        env_steps=root.start_steps + root.env_steps,
    )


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


def direct_scaling(job: JobConfig, contexts: ContextSet) -> ContextScaling:
    """The space pi_direct-cluster clusters and routes in (``experiment.standardize_direct``)."""
    standardize = job.experiment is not None and job.experiment.standardize_direct
    return ContextScaling.fit(contexts.observed, standardize=standardize)


def _direct_nodes(name: str, job: JobConfig, contexts: ContextSet) -> list[NodeRecord]:
    part = direct_partition(
        contexts.observed,
        job.clustering,
        min_size=job.tree.min_cluster_size,
        scaling=direct_scaling(job, contexts),
    )
    if part is None:  # no admissible partition: direct clustering keeps one cluster
        return [_node(f"{name}.0", job, contexts.ids, split_reason="no admissible partition")]
    return [
        _node(
            f"{name}.{j}",
            job,
            contexts.ids[part.labels == j],
            centroid=part.centroids[j].astype(np.float32).tolist(),
            k=part.k,
            k_silhouette=part.silhouette,
        )
        for j in range(part.k)
    ]


def _method_nodes(name: MethodName, job: JobConfig, contexts: ContextSet) -> list[NodeRecord]:
    """One baseline method's policies as depth-0 nodes named ``<method>[.<j>]``."""
    if name.family in ("base", "base_fair"):
        return [_node(name.name, job, contexts.ids)]
    if name.family == "direct":
        return _direct_nodes(name.name, job, contexts)
    groups = _true_groups(contexts)
    return [
        _node(f"{name.name}.{i}", job, contexts.ids[groups == g])
        for i, g in enumerate(dict.fromkeys(groups.tolist()))
    ]


def baseline_nodes(*, job: JobConfig, contexts: ContextSet, methods: list[str]) -> list[NodeRecord]:
    """The baseline policies of ``methods`` (method names) as depth-0 nodes, base_fair first."""
    names = [MethodName.parse(m) for m in methods if m != "algo1"]
    names.sort(key=lambda n: (BASELINES.index(n.family), n.critic))
    return [node for name in names for node in _method_nodes(name, job, contexts)]


def starts_from_tree(job: JobConfig, node_id: str) -> bool:
    """Whether a baseline policy starts from the tree's root: an F1 cluster baseline of a
    tree whose children start from their parent."""
    method = method_of_node(node_id)
    continued = job.tree.init != "scratch"
    return continued and method.family in CLUSTER_BASELINES and method.critic == "f1"


def baseline_plan(
    job: JobConfig, node: NodeRecord, *, fair_steps: int, start: TreeStart | None
) -> TrialPlan:
    """A baseline policy's trial: from scratch, or, for one that starts from the tree's root
    (:func:`starts_from_tree`), as the tree's children do (its weights, or its whole
    algorithm, the budget on top of the root's env steps: the node's ``start_steps``, which
    its trainer sets); base_fair gets ``fair_steps``."""
    method = method_of_node(node.node_id)
    fair = fair_steps if method.family == "base_fair" else None
    plan = partial(plan_trial, job, node_id=node.node_id, members=node.members)
    if start is None or not starts_from_tree(job, node.node_id):
        return plan(architecture=method.critic, env_steps=fair)
    if start.init == "parent":
        return plan(parent_checkpoint=start.checkpoint)
    budget = start.env_steps + node_budget(job, len(node.members))
    return plan(restore_from=start.checkpoint, env_steps=budget)


def method_of_node(node_id: str) -> MethodName:
    """The method a baseline node belongs to ("direct-f1.0" -> direct with F1)."""
    return MethodName.parse(node_id.split(".")[0])


def train_baselines(
    *,
    job: JobConfig,
    contexts: ContextSet,
    run_dir: str,
    methods: list[str],
) -> TreeState:
    """Train (or resume) the baseline policies of a cell without a tree, as the trials of
    one Tuner (with a tree they train in its experiment:
    :mod:`ctxtree.experiments.baseline_trials`); ``methods`` has no base_fair, whose
    budget is the tree's."""
    store = TreeStore(run_dir)
    nodes = baseline_nodes(job=job, contexts=contexts, methods=methods)
    state, _ = store.start_or_resume(job, contexts, TreeState(nodes={n.node_id: n for n in nodes}))
    pending = state.pending()
    if pending:
        plans = [baseline_plan(job, n, fair_steps=0, start=None) for n in pending]
        train_policies(
            job=job, store=store, contexts=contexts, nodes=pending, state=state, plans=plans
        )
        store.write_tree(state)
    return state


@dataclass(frozen=True)
class MethodPolicy:
    """One method's policies behind one router (a :class:`~ctxtree.training.policy.Policy`).

    ``clusters`` maps each policy key to the training contexts it owns (the paper's G_k);
    ``env_steps`` and ``wall_s`` sum over every policy the method trained (the tree's inner
    nodes included), ``wall_s`` in trial seconds (parallel trials both count).
    """

    name: str
    clusters: dict[str, np.ndarray]
    checkpoints: dict[str, str]
    env_steps: int
    wall_s: float
    router: Router

    def route(self, contexts: ContextSet) -> np.ndarray:
        """The policy key of each context (training contexts by membership, else the rule)."""
        return self.router.route_set(contexts)

    def policy(self, key: str) -> GreedyPolicy:
        """The greedy policy behind ``key``."""
        return GreedyPolicy.load(self.checkpoints[key])

    def act(self, obs: np.ndarray, context: np.ndarray) -> np.ndarray:
        """Greedy actions, each row from the policy its context routes to."""
        keys = self.router.route(context)
        return act_routed(self.policy, np.asarray(obs), np.asarray(context), keys)


def load_algo1(run_dir: str) -> MethodPolicy:
    """Algorithm 1's composite policy of a finished tree; its budget counts every node
    trained, pruned ones and continuations included."""
    composite = CompositePolicy.load(run_dir)
    leaves = [n for n in composite.nodes.values() if not composite.children[n.node_id]]
    trained = TreeStore(run_dir).read_tree().nodes.values()
    return MethodPolicy(
        name="algo1",
        clusters={n.node_id: np.asarray(n.members) for n in leaves},
        checkpoints={n.node_id: composite.acting[n.node_id] for n in leaves},
        env_steps=sum(n.env_steps for n in trained),
        wall_s=sum(n.wall_s for n in trained),
        router=composite.router,
    )


def load_baseline(method: str, run_dir: str) -> MethodPolicy:
    """A baseline method (base, base_fair, direct, oracle) of a finished baselines dir."""
    store = TreeStore(run_dir)
    state = store.read_tree()
    nodes = [n for k, n in state.nodes.items() if method_of_node(k).name == method]
    bad = [n.node_id for n in nodes if n.status != NodeStatus.DONE]
    if not nodes or bad:
        raise ValueError(f"{run_dir}: {method} is not trained (nodes not done: {bad})")
    store.verify(state, nodes)
    train = store.read_contexts()
    return MethodPolicy(
        name=method,
        clusters={n.node_id: np.asarray(n.members) for n in nodes},
        checkpoints={n.node_id: n.trained_checkpoint() for n in nodes},
        # a cluster baseline started from the tree's root: the root's env steps once
        env_steps=sum(n.env_steps for n in nodes) + max(n.start_steps for n in nodes),
        wall_s=sum(n.wall_s for n in nodes),
        router=Router.of_members(
            contexts=train,
            owner={int(c): n.node_id for n in nodes for c in n.members},
            unseen=_unseen_rule(method, nodes, train, store.run.read_job()),
        ),
    )


def _true_groups(contexts: ContextSet) -> np.ndarray:
    """The declared true group of each context (the oracle needs them)."""
    if contexts.groups is None:
        raise ValueError("the oracle needs true groups (contexts.groups)")
    return contexts.groups


def _unseen_rule(
    method: str, nodes: list[NodeRecord], train: ContextSet, job: JobConfig
) -> UnseenRule:
    """Where a baseline sends contexts it was not trained on."""
    family = MethodName.parse(method).family
    if family == "oracle":
        group_of = dict(zip(train.ids.tolist(), _true_groups(train).tolist(), strict=True))
        return ByGroup({group_of[n.members[0]]: n.node_id for n in nodes})
    if family == "direct" and nodes[0].centroid is not None:
        return NearestCentroid(
            keys=[n.node_id for n in nodes],
            centroids=np.array([n.centroid for n in nodes], dtype=np.float64),
            space=direct_scaling(job, train),
        )
    return Single(nodes[0].node_id)
