"""Learning thresholds: PPO, A2C and APPO, F1 and F0, on contextual CartPole (slow)."""

from __future__ import annotations

import pytest

from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import load_job
from ctxtree.training.algorithm import build_algorithm_config, train_policy

from conftest import JOBS

# (algorithm, env-step budget, minimum smoothed return); random play scores ~22.
BUDGETS = {"ppo": (20_000, 80.0), "a2c": (40_000, 50.0), "appo": (40_000, 50.0)}


@pytest.mark.slow
@pytest.mark.parametrize("architecture", ["f1", "f0"])
@pytest.mark.parametrize("algorithm", list(BUDGETS))
def test_algorithm_learns_contextual_cartpole(ray_local, algorithm, architecture):
    job = load_job(JOBS / "dummy-cartpole.yaml")
    contexts = sample_contexts(job.contexts)
    budget, threshold = BUDGETS[algorithm]
    algo = build_algorithm_config(
        job=job, contexts=contexts, algorithm=algorithm, architecture=architecture
    ).build_algo()
    try:
        result = train_policy(algo, env_steps=budget)
    finally:
        algo.stop()
    assert result.return_mean >= threshold, result.history[-5:]
