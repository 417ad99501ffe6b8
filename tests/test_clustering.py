"""Split rules on synthetic embeddings."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.metrics import adjusted_rand_score

from ctxtree.config.tree import ClusteringConfig, TreeConfig
from ctxtree.tree import clustering
from ctxtree.tree.clustering import partition
from ctxtree.tree.split_rule import decide_split


def blobs(*centres, n: int = 30, std: float = 0.1, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.concatenate([rng.normal(c, std, size=(n, 2)) for c in centres])


def test_two_clear_blobs_split_in_two():
    x = blobs((0, 0), (5, 5))
    part = partition(x, ClusteringConfig())
    assert part.k == 2 and part.silhouette > 0.9 and sorted(part.sizes()) == [30, 30]


def test_three_blobs_give_k3():
    part = partition(blobs((0, 0), (5, 5), (0, 5)), ClusteringConfig(k_max=6))
    assert part.k == 3


def test_a_node_above_the_fit_sample_is_fitted_on_a_sample_and_every_member_assigned(
    monkeypatch,
):
    x = blobs((0, 0), (5, 5), (0, 5), n=2000, std=0.5)
    whole = partition(x, ClusteringConfig(silhouette_sample=6000))
    monkeypatch.setattr(clustering, "FIT_SAMPLE", 300)
    sampled = partition(x, ClusteringConfig(silhouette_sample=6000))
    assert sampled.k == whole.k == 3 and len(sampled.labels) == len(x)
    assert adjusted_rand_score(whole.labels, sampled.labels) == 1.0
    # the same members per cluster, so the same centres (up to the clusters' order)
    np.testing.assert_allclose(np.sort(sampled.centroids, 0), np.sort(whole.centroids, 0))


def test_fixed_k_is_used():
    assert partition(blobs((0, 0), (5, 5), (0, 5)), ClusteringConfig(k=2)).k == 2


def test_dbscan_finds_the_blobs_and_absorbs_noise():
    x = np.concatenate([blobs((0, 0), (5, 5)), [[2.5, 2.5]]])
    part = partition(x, ClusteringConfig(method="dbscan", dbscan_eps=0.3, dbscan_min_samples=4))
    assert part.k == 2 and len(part.labels) == 61 and part.labels.min() >= 0


def _decide(x, *, node_silhouette, depth, tree, clustering):
    """The split rule on the best partition of ``x`` (as Algorithm 1 clusters a node)."""
    part = partition(x, clustering, min_size=tree.min_cluster_size)
    return decide_split(partition=part, node_silhouette=node_silhouette, depth=depth, tree=tree)


def test_one_blob_does_not_split_under_structure():
    d = _decide(
        blobs((0, 0), n=60, std=1.0),
        node_silhouette=None,
        depth=0,
        tree=TreeConfig(rule="structure", threshold=0.5),
        clustering=ClusteringConfig(),
    )
    assert not d.split and d.rule_value < 0.5 and "threshold" in d.reason


def test_paper_rule_root_always_splits_tight_child_does_not():
    x = blobs((0, 0), (5, 5))
    tree, clus = TreeConfig(rule="paper", epsilon=0.5), ClusteringConfig()
    root = _decide(x, node_silhouette=None, depth=0, tree=tree, clustering=clus)
    assert root.split and root.rule_value is None and "root" in root.reason
    child_sil = root.partition.child_silhouette(0)
    child = _decide(
        x[root.partition.labels == 0],
        node_silhouette=child_sil,
        depth=1,
        tree=tree,
        clustering=clus,
    )
    assert child_sil > 0.9 and not child.split and child.rule_value == pytest.approx(child_sil)
    loose = _decide(x, node_silhouette=0.2, depth=1, tree=tree, clustering=clus)
    assert loose.split and "0.200 < epsilon" in loose.reason


def test_minimum_size_rejects_partitions_with_small_children():
    x = np.concatenate([blobs((0, 0), n=40), blobs((9, 9), n=3, seed=1)])
    assert partition(x, ClusteringConfig(k=2), min_size=1).k == 2
    assert partition(x, ClusteringConfig(k=2), min_size=5) is None
    d = _decide(
        x,
        node_silhouette=None,
        depth=0,
        tree=TreeConfig(min_cluster_size=5),
        clustering=ClusteringConfig(k=2),
    )
    assert not d.split and ">= 5 contexts" in d.reason


def test_max_depth_is_respected():
    d = _decide(
        blobs((0, 0), (5, 5)),
        node_silhouette=None,
        depth=2,
        tree=TreeConfig(max_depth=2),
        clustering=ClusteringConfig(),
    )
    assert not d.split and "max depth" in d.reason


def test_large_nodes_use_a_silhouette_sample():
    x = blobs((0, 0), (5, 5), n=400)
    part = partition(x, ClusteringConfig(k=2, silhouette_sample=100))
    assert np.isnan(part.sample_silhouettes).sum() == 700
    assert part.silhouette > 0.9 and part.child_silhouette(0) > 0.9


def test_direct_partition_follows_the_raw_scale_unless_standardised():
    from sklearn.metrics import adjusted_rand_score

    from ctxtree.tree.clustering import ContextScaling, direct_partition

    rng = np.random.default_rng(0)
    # feature 0: two far groups (+-100); feature 1: two close but tight groups (+-1)
    x = np.column_stack(
        [
            np.repeat([-100.0, 100.0], 40) + rng.normal(0, 20, 80),
            np.tile(np.repeat([-1.0, 1.0], 20), 2) + rng.normal(0, 0.05, 80),
        ]
    )
    by_f0 = np.repeat([0, 1], 40)
    by_f1 = np.tile(np.repeat([0, 1], 20), 2)
    raw = direct_partition(x, ClusteringConfig(k=2), scaling=ContextScaling())
    std = direct_partition(
        x, ClusteringConfig(k=2), scaling=ContextScaling.fit(x, standardize=True)
    )
    assert adjusted_rand_score(by_f0, raw.labels) == 1.0
    assert adjusted_rand_score(by_f1, std.labels) == 1.0
