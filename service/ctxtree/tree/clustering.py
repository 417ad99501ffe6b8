"""Clustering contexts: one node's embeddings, or (pi_direct-cluster) the raw context vectors.

``partition`` clusters one node's embeddings (K-means with K fixed or chosen by the highest
silhouette, or DBSCAN); :mod:`ctxtree.tree.split_rule` decides whether the node splits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sklearn.cluster import DBSCAN, KMeans
from sklearn.metrics import silhouette_samples

from ctxtree.config.tree import ClusteringConfig

FIT_SAMPLE = 100_000
"""K-means of a node with more members is fitted on a seeded sample of this many and then
assigns every member to its nearest centre: the centres of a 100k sample of a few
well-separated clusters are those of the whole node, at a tenth of the cost at N = 1M."""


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


def _kmeans_labels(x: np.ndarray, k: int, cfg: ClusteringConfig) -> np.ndarray:
    """K-means labels of every row; fitted on a seeded sample of a node above FIT_SAMPLE."""
    model = KMeans(n_clusters=k, n_init=cfg.n_init, random_state=cfg.seed)
    if len(x) <= FIT_SAMPLE:
        return model.fit_predict(x)
    idx = np.random.default_rng(cfg.seed).choice(len(x), FIT_SAMPLE, replace=False)
    return model.fit(x[idx]).predict(x)


def _kmeans(x: np.ndarray, cfg: ClusteringConfig, min_size: int) -> Partition | None:
    """Best-silhouette K-means over the candidate Ks whose every cluster has min_size."""
    ks = [cfg.k] if cfg.k else list(range(2, min(cfg.k_max, len(x) - 1) + 1))
    best: Partition | None = None
    for k in ks:
        if k > len(x) - 1:
            continue
        labels = _kmeans_labels(x, k, cfg)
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
class ContextScaling:
    """The space pi_direct-cluster clusters raw contexts in: as they are, or standardised.

    Fitted once on the training contexts; the clustering and the routing of unseen contexts
    both go through it, so they cannot disagree.
    """

    mean: np.ndarray | float = 0.0
    std: np.ndarray | float = 1.0

    @classmethod
    def fit(cls, contexts: np.ndarray, *, standardize: bool) -> ContextScaling:
        """Per-feature standardisation of ``contexts`` (N x d), or the identity."""
        if not standardize:
            return cls()
        x = np.asarray(contexts, dtype=np.float64)
        return cls(mean=x.mean(axis=0), std=np.maximum(x.std(axis=0), 1e-12))

    def __call__(self, contexts: np.ndarray) -> np.ndarray:
        return (np.asarray(contexts, dtype=np.float64) - self.mean) / self.std


def direct_partition(
    contexts: np.ndarray, cfg: ClusteringConfig, *, min_size: int = 1, scaling: ContextScaling
) -> Partition | None:
    """pi_direct-cluster's clustering: the same K choice, on the (scaled) raw context vectors.

    The paper clusters the raw contexts (the identity scaling); standardising each feature
    first is offered as an option. Centroids are in the scaled space.
    """
    return partition(scaling(contexts), cfg, min_size=min_size)
