"""Clustering context embeddings, and the split rules of Algorithm 1.

``partition`` clusters one node's embeddings (K-means with K fixed or chosen by the highest
silhouette, or DBSCAN); ``decide_split`` applies the configured rule and says why a node did
or did not split, with the value the rule computed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sklearn.cluster import DBSCAN, KMeans
from sklearn.metrics import adjusted_rand_score, normalized_mutual_info_score, silhouette_samples

from ctxtree.tree_config import ClusteringConfig, TreeConfig


@dataclass(frozen=True)
class Partition:
    """A clustering of one node's contexts."""

    labels: np.ndarray
    """Cluster index (0..k-1) per context, in the node's member order."""
    k: int
    silhouette: float
    """Mean silhouette over all members."""
    sample_silhouettes: np.ndarray
    """Silhouette of each member (NaN for members outside the silhouette sample of a large
    node); a child's silhouette is the mean over its members."""
    centroids: np.ndarray
    """k x q cluster centres in embedding space (routing of unseen contexts)."""

    def child_silhouette(self, label: int) -> float:
        """Mean silhouette of the members of cluster ``label``."""
        return float(np.nanmean(self.sample_silhouettes[self.labels == label]))

    def sizes(self) -> list[int]:
        return np.bincount(self.labels, minlength=self.k).tolist()


def _make(x: np.ndarray, labels: np.ndarray, cfg: ClusteringConfig) -> Partition:
    """A Partition with silhouettes (exact, or on a seeded sample for large nodes)."""
    k = int(labels.max()) + 1
    samples = np.full(len(x), np.nan)
    if len(x) <= cfg.silhouette_sample:
        samples[:] = silhouette_samples(x, labels)
    else:
        idx = np.random.default_rng(cfg.seed).choice(len(x), cfg.silhouette_sample, replace=False)
        samples[idx] = silhouette_samples(x[idx], labels[idx])
    centroids = np.stack([x[labels == j].mean(axis=0) for j in range(k)])
    return Partition(
        labels=labels,
        k=k,
        silhouette=float(np.nanmean(samples)),
        sample_silhouettes=samples,
        centroids=centroids,
    )


def _kmeans(x: np.ndarray, cfg: ClusteringConfig, min_size: int) -> Partition | None:
    """Best-silhouette K-means over the candidate Ks whose every cluster has min_size."""
    ks = [cfg.k] if cfg.k else list(range(2, min(cfg.k_max, len(x) - 1) + 1))
    best: Partition | None = None
    for k in ks:
        if k > len(x) - 1:
            continue
        labels = KMeans(n_clusters=k, n_init=cfg.n_init, random_state=cfg.seed).fit_predict(x)
        if len(np.unique(labels)) < k or np.bincount(labels).min() < min_size:
            continue
        candidate = _make(x, labels, cfg)
        if best is None or candidate.silhouette > best.silhouette:
            best = candidate
    return best


def _dbscan(x: np.ndarray, cfg: ClusteringConfig, min_size: int) -> Partition | None:
    """DBSCAN on standardised embeddings; noise points join the nearest cluster."""
    z = (x - x.mean(axis=0)) / np.maximum(x.std(axis=0), 1e-12)
    raw = DBSCAN(eps=cfg.dbscan_eps, min_samples=cfg.dbscan_min_samples).fit_predict(z)
    clusters = sorted(set(raw.tolist()) - {-1})
    if len(clusters) < 2:
        return None
    remap = {c: i for i, c in enumerate(clusters)}
    labels = np.array([remap.get(c, -1) for c in raw])
    centres = np.stack([z[labels == i].mean(axis=0) for i in range(len(clusters))])
    noise = labels == -1
    if noise.any():
        dist = ((z[noise, None, :] - centres[None]) ** 2).sum(-1)
        labels[noise] = dist.argmin(axis=1)
    if np.bincount(labels).min() < min_size:
        return None
    return _make(x, labels, cfg)


def partition(embeddings: np.ndarray, cfg: ClusteringConfig, *, min_size: int = 1):
    """Cluster ``embeddings`` (N x q); None when no partition with >= 2 valid clusters exists.

    Returns:
        Partition | None
    """
    x = np.asarray(embeddings, dtype=np.float64)
    if len(x) < max(3, 2 * min_size):
        return None
    return _kmeans(x, cfg, min_size) if cfg.method == "kmeans" else _dbscan(x, cfg, min_size)


@dataclass(frozen=True)
class SplitDecision:
    """Whether a node splits, why, the value the rule computed, and the partition used."""

    split: bool
    reason: str
    rule_value: float | None
    partition: Partition | None


def decide_split(
    *,
    embeddings: np.ndarray,
    node_silhouette: float | None,
    depth: int,
    tree: TreeConfig,
    clustering: ClusteringConfig,
) -> SplitDecision:
    """Apply Algorithm 1's stopping criterion to one trained node.

    Args:
        embeddings: phi_c of the node's members, from the node's own trained critic.
        node_silhouette: the node's silhouette in the partition that created it (None: root).
        depth: the node's depth (root 0).
    """
    if depth >= tree.max_depth:
        return SplitDecision(False, f"max depth {tree.max_depth} reached", None, None)
    part = partition(embeddings, clustering, min_size=tree.min_cluster_size)
    if tree.rule == "paper":
        value = node_silhouette
        if value is not None and value >= tree.epsilon:
            return SplitDecision(
                False, f"silhouette {value:.3f} >= epsilon {tree.epsilon}", value, part
            )
        why = (
            "root is always a candidate"
            if value is None
            else (f"silhouette {value:.3f} < epsilon {tree.epsilon}")
        )
    else:
        value = None if part is None else part.silhouette
        if value is not None and value < tree.threshold:
            return SplitDecision(
                False, f"best silhouette {value:.3f} < threshold {tree.threshold}", value, part
            )
        why = "" if value is None else f"best silhouette {value:.3f} >= threshold {tree.threshold}"
    if part is None:
        return SplitDecision(
            False,
            f"no partition with every cluster >= {tree.min_cluster_size} contexts",
            value,
            None,
        )
    return SplitDecision(True, f"{why}: K={part.k} (silhouette {part.silhouette:.3f})", value, part)


def direct_partition(
    contexts: np.ndarray, cfg: ClusteringConfig, *, min_size: int = 1, standardize: bool = False
) -> Partition | None:
    """pi_direct-cluster's clustering: the same K choice, on the raw context vectors.

    The paper clusters the raw contexts (``standardize=False``); standardising each feature
    first is offered as an option.
    """
    x = np.asarray(contexts, dtype=np.float64)
    if standardize:
        x = (x - x.mean(axis=0)) / np.maximum(x.std(axis=0), 1e-12)
    return partition(x, cfg, min_size=min_size)


@dataclass(frozen=True)
class ClusterQuality:
    """How well a clustering recovers the declared true groups."""

    ari: float
    """Adjusted Rand index (1: identical partitions, about 0: chance)."""
    nmi: float
    """Normalised mutual information (0..1)."""
    pearson: float
    """The paper's Pearson correlation, generalised: r between each context's true-group
    indicators and their means over its cluster (the correlation ratio; equals |phi| for
    two clusters and two groups, 0 when every cluster has the population's group mix)."""


def cluster_quality(labels: np.ndarray, groups: np.ndarray) -> ClusterQuality:
    """ARI, NMI and the paper's Pearson correlation of cluster ``labels`` to true ``groups``."""
    labels, groups = np.asarray(labels), np.asarray(groups)
    onehot = (groups[:, None] == np.unique(groups)[None, :]).astype(np.float64)
    cluster_means = np.zeros_like(onehot)
    for label in np.unique(labels):
        rows = labels == label
        cluster_means[rows] = onehot[rows].mean(axis=0)
    # The cluster means are the least-squares fit of the indicators on the clusters, so
    # r = sqrt(between-cluster / total sum of squares).
    total = float(np.sum((onehot - onehot.mean(axis=0)) ** 2))
    between = float(np.sum((cluster_means - onehot.mean(axis=0)) ** 2))
    pearson = float(np.sqrt(between / total)) if total > 0 else 0.0
    return ClusterQuality(
        ari=float(adjusted_rand_score(groups, labels)),
        nmi=float(normalized_mutual_info_score(groups, labels)),
        pearson=pearson,
    )
