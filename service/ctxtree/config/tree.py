"""The ``clustering`` and ``tree`` sections: how embeddings are clustered, when a node splits."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from ctxtree.config.base import MAX_BATCH, MAX_DEPTH, MAX_K, Count, Seed, Steps, StrictSection


class ClusteringConfig(StrictSection):
    """Clustering of context embeddings (scikit-learn)."""

    method: Literal["kmeans", "dbscan"] = "kmeans"
    """kmeans (K fixed or chosen by the best silhouette) or dbscan."""
    k: int | None = Field(default=None, ge=2, le=MAX_K)
    """Fixed number of clusters for K-means; None chooses K in 2..k_max by silhouette."""
    k_max: int = Field(default=4, ge=2, le=MAX_K)
    """Largest K tried when choosing by silhouette."""
    seed: Seed = 0
    """K-means seed."""
    n_init: int = Field(default=10, ge=1, le=1000)
    """K-means restarts."""
    dbscan_eps: float = Field(default=0.5, gt=0)
    """DBSCAN neighbourhood radius, in units of the embeddings' standard deviation."""
    dbscan_min_samples: Count = 5
    """DBSCAN core-point threshold."""
    silhouette_sample: int = Field(default=5000, ge=100, le=MAX_BATCH)
    """Silhouettes are exact up to this many members, else computed on a seeded sample of
    this size (silhouettes cost O(N^2))."""
    metric: Literal["value", "raw"] = "value"
    """Embedding metric: "value" (distances = mean squared value differences; see
    ctxtree.models.f1) or "raw" (phi_c as the paper writes it)."""


class TreeConfig(StrictSection):
    """Algorithm 1's tree: split rule, depth, sizes, children's initialisation, budgets.

    The defaults are the *probed tree*: children start as their parent continued, each
    split is probed at a quarter of its children's budget and undone there unless ahead
    (the rest of the budget going to the parent's continuation), and a split that passes is
    judged after the children's whole budget against the parent continued for the same env
    steps (or the parent as it stands where it is significantly ahead of that
    continuation), so a split stays only where it beat what the same compute bought without
    it (docs/method.md, "Children that earn their budget"). The paper's children are
    ``init: scratch, probe_at: null``; its judgement ``judge_against: parent, undo: whole,
    keep_child: significant, net_gain_test: point``.
    """

    rule: Literal["paper", "structure"] = "paper"
    """paper: split while the node's silhouette (its members' mean silhouette in the partition
    that created it; the root has none and always splits) is below epsilon.
    structure: split while the best-K silhouette of the node's own embeddings >= threshold."""
    epsilon: float = Field(default=0.5, ge=-1, le=1)
    """The paper's threshold (rule: paper)."""
    threshold: float = Field(default=0.5, ge=-1, le=1)
    """Minimum silhouette of a node's own partition (rule: structure)."""
    max_depth: int = Field(default=2, ge=0, le=MAX_DEPTH)
    """J: nodes at this depth never split (0: root only)."""
    min_cluster_size: Count = 5
    """A partition with a smaller child is not used."""
    init: Literal["scratch", "parent", "continue"] = "continue"
    """Children start as their parent continued ("continue", the default: the parent's whole
    algorithm restored - weights, statistics, optimiser - so a child starts as the parent's
    policy and specialises on its own contexts, the same start as the continuation it is
    judged against), from scratch (the paper), or from their parent's weights with their
    own context and state statistics ("parent")."""
    env_steps: Steps | None = None
    """Per-node budget; None uses training.env_steps."""
    budget: Literal["equal", "proportional"] = "equal"
    """equal: every node (and every baseline policy) gets the per-node budget (the paper);
    proportional: a node gets the budget times its share of all contexts, so each tree level
    costs one budget in total (baselines' cluster policies follow the same rule)."""
    prune: bool = True
    """A split must pay: once a node's children are trained (``judge_at``), each is compared
    with the alternative (``judge_against``) on the child's contexts (paired episodes). The
    split pays when some child is better (``keep_child``) and the net gain on the node's
    contexts (the children's differences weighted by their contexts) is above 0
    (``net_gain_test``); under ``undo: partial`` only the children that are better stay and
    the others' contexts go back to the alternative's policy. A split that does not pay is
    undone (children kept as ``pruned``, the node is a leaf again and the composite routes
    to it, or to its continuation)."""
    judge_against: Literal["parent", "continued", "best"] = "best"
    """What a child is judged against (``prune``): "best" (the default), the continuation,
    or the parent as it stands where it is ahead of its continuation on the children's
    episodes with the 95% interval of the difference (each child's mean weighted by its
    contexts) above 0: a split must beat both not training on and training on unsplit, for
    the continuation alone is the weaker one where more training makes the learner worse,
    and a pick by the point estimate alone takes noise for that where the two are close;
    "continued", the compute-matched alternative alone: the parent trained on, on all its
    contexts, for as many env steps as its children spent by then (its continuation);
    "parent", its parent's policy as it stands (the paper's rule, which a child can beat by
    training alone while the parent still learns). The contexts of undone children go to the
    alternative judged against; a continuation that serves them trains on with the
    undone children's unspent budget."""
    continuations: int = Field(default=1, ge=1, le=4)
    """How many continuations a split trains (``judge_against: continued``), each from the
    parent's algorithm with its own training seed and the same env steps: the children are
    judged against the best of them on the children's episodes (which then acts for any
    undone contexts), so a split pays only when it beats what retraining the parent with
    other luck gives, not one retraining's luck (their spread is recorded per split)."""
    judge_at: float = Field(default=1.0, gt=0, le=1)
    """Share of a child's budget after which its split is judged (``prune``): 1 judges after
    the full budget; below 1 (early judgement), children train this share, are judged,
    and only the children that pay train the rest of their budget."""
    probe_at: float | None = Field(default=0.25, gt=0, lt=1)
    """Share of a child's budget after which its split is probed first (beyond the paper;
    below ``judge_at``; None: no probe, the paper's tree): a futility check, judged as at
    ``judge_at`` but leniently (some child ahead of the alternative and the net gain's
    point estimate above 0). A split that fails it is undone there, its children's unspent
    budget going to the continuation; one that passes trains on to ``judge_at`` and is
    judged in full. Children that start from scratch are far behind a continued parent at a
    probe: with ``init: scratch`` set ``probe_at: null``."""
    undo: Literal["whole", "partial"] = "partial"
    """partial (the default): only the children that are better (``keep_child``) are kept,
    the others' contexts go back to the alternative; whole: a split that pays keeps all its
    children, one that does not is undone whole (the paper's rule)."""
    keep_child: Literal["significant", "ahead"] = "ahead"
    """Which children pay (``prune``): "ahead" (the default), those whose mean return is
    above the alternative's, so that whether the split pays is the net gain's test alone
    (``net_gain_test``, pooled over the children kept: with "interval", a split pays when
    its gain is significant, though no child alone is); "significant", those that beat the
    alternative with p < ``prune_alpha`` (the paper's rule, per child)."""
    net_gain_test: Literal["point", "interval"] = "interval"
    """How the split's net gain must be above 0: the lower bound of its 95% interval (the
    default; stratified paired bootstrap over the children's episodes) or its point
    estimate (the paper's rule)."""
    noise_margin: Literal["none", "spread"] = "none"
    """What the net gain must also exceed (``prune``): nothing, or "spread", the spread of
    the split's continuations (best minus worst, ``continuations`` >= 2): a gain no larger
    than what retraining alone moved is not taken for one (the test's bound, point or
    interval, must be above it)."""
    prune_episodes: int = Field(default=100, ge=10, le=MAX_BATCH)
    """Paired episodes per child in that comparison (stratified by true group)."""
    prune_alpha: float = Field(default=0.05, gt=0, lt=1)
    """Significance a child must reach under ``keep_child: significant`` (two-sided paired
    t-test, child better)."""
    min_node_steps: Steps = 1
    """Floor of a node's budget under ``budget: proportional`` (a cluster of 5% of the
    contexts would otherwise get 5% of the budget); at most the per-node budget."""
    stop_return: float | None = None
    """Optionally stop a node early once its smoothed return reaches this value."""
    max_failures: int = Field(default=1, ge=0, le=100)
    """Tune retries of a failing trial before the node is marked failed."""

    @property
    def first_judgement(self) -> float:
        """Share of a child's budget at its split's first judgement (the probe, or
        ``judge_at``)."""
        return self.judge_at if self.probe_at is None else self.probe_at

    @property
    def trains_continuations(self) -> bool:
        """Whether a split trains its parent's continuation(s) to be judged against."""
        return self.prune and self.judge_against != "parent"
