"""Paper Figure 2, end to end: raw K-means splits by c1, the F1 critic's embedding by c2."""

from __future__ import annotations

import numpy as np
from sklearn.cluster import KMeans
from sklearn.metrics import adjusted_rand_score

from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import load_job
from ctxtree.training.algorithm import build_algorithm_config, learner_embeddings, train_policy

from conftest import JOBS


def _kmeans2(x: np.ndarray) -> np.ndarray:
    return KMeans(n_clusters=2, n_init=10, random_state=0).fit_predict(x)


def test_value_embedding_ignores_the_irrelevant_context_feature(ray_local):
    job = load_job(JOBS / "demo-toy.yaml")
    contexts = sample_contexts(job.contexts)
    by_c1 = (contexts.params["c1"] > 0).astype(int)
    by_c2 = (contexts.params["c2"] > 4.5).astype(int)

    raw = _kmeans2(contexts.observed)
    assert adjusted_rand_score(by_c1, raw) >= 0.9
    assert adjusted_rand_score(by_c2, raw) <= 0.1

    algo = build_algorithm_config(job=job, contexts=contexts, architecture="f1").build_algo()
    try:
        train_policy(algo, env_steps=job.training.env_steps)
        embedded = _kmeans2(learner_embeddings(algo, contexts.observed))
    finally:
        algo.stop()
    assert adjusted_rand_score(by_c2, embedded) >= 0.9
    assert adjusted_rand_score(by_c1, embedded) <= 0.1
