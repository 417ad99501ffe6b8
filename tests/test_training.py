"""Real RLlib training: PPO with F1 on contextual CartPole, checkpoints, greedy evaluation."""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch

from ctxtree.envs import env_config, make_env
from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import load_job
from ctxtree.training.algorithm import (
    NoSamplesError,
    build_algorithm_config,
    learner_embeddings,
    train_policy,
)
from ctxtree.training.policy import GreedyPolicy, greedy_returns, load_module

from conftest import JOBS

BUDGET = 20_000
THRESHOLD = 80.0  # random play: ~22 on dummy-cartpole


@pytest.fixture(scope="module")
def trained(ray_local, tmp_path_factory):
    job = load_job(JOBS / "dummy-cartpole.yaml")
    contexts = sample_contexts(job.contexts)
    algo = build_algorithm_config(job=job, contexts=contexts, architecture="f1").build_algo()
    rows: list[dict] = []
    result = train_policy(algo, env_steps=BUDGET, progress=lambda row, final: rows.append(row))
    ckpt = tmp_path_factory.mktemp("ckpt")
    algo.save_to_path(ckpt)
    yield job, contexts, algo, result, rows, ckpt
    algo.stop()


def test_ppo_f1_learns_contextual_cartpole_within_budget(trained):
    _, _, _, result, rows, _ = trained
    assert result.env_steps >= BUDGET and result.env_steps < BUDGET + 2100
    assert len(rows) == result.iterations and rows[-1]["env_steps"] == result.env_steps
    assert result.return_mean >= THRESHOLD, result.history


def test_checkpoint_embeddings_equal_the_trained_learner(trained):
    _, contexts, algo, _, _, ckpt = trained
    live = learner_embeddings(algo, contexts.observed)
    restored = load_module(ckpt).context_embeddings(contexts.observed)
    np.testing.assert_array_equal(live, restored)
    assert live.shape == (len(contexts), 8) and np.isfinite(live).all()


def test_greedy_policy_from_checkpoint_reproduces_rllib_evaluation(trained):
    job, contexts, algo, _, _, ckpt = trained
    rllib = [algo.evaluate()["env_runners"]["episode_return_mean"] for _ in range(2)]
    policy = GreedyPolicy.load(ckpt)
    env = make_env(
        env_config(
            family="cartpole", contexts=contexts, max_episode_steps=job.env.max_episode_steps
        )
    )
    ours = greedy_returns(policy, env, episodes=40, seed=123)
    assert abs(np.mean(rllib) - ours.mean()) <= max(20.0, 0.15 * ours.mean()), (rllib, ours)


class _Stalled:
    """An Algorithm stand-in whose iterations never sample (the real case: APPO aggregator
    actors waiting for CPUs that do not exist); only train_policy's loop is under test."""

    def train(self) -> dict:
        return {"env_runners": {"num_env_steps_sampled_lifetime": 100}}


def test_an_iteration_that_samples_nothing_fails_loudly():
    with pytest.raises(NoSamplesError, match="sampled or trained nothing"):
        train_policy(_Stalled(), env_steps=1000)


COLD_TRIAL = """
import sys
import ray
import torch
from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import load_job
from ctxtree.training.algorithm import build_algorithm_config, train_policy

ray.init(num_cpus=1, include_dashboard=False)
job = load_job(sys.argv[1])
for algorithm in ("ppo", "a2c"):
    contexts = sample_contexts(job.contexts)
    algo = build_algorithm_config(job=job, contexts=contexts, algorithm=algorithm).build_algo()
    train_policy(algo, env_steps=1000)
    algo.save_to_path(sys.argv[2] + "/" + algorithm)
    algo.restore_from_path(sys.argv[2] + "/" + algorithm)
    algo.stop()
assert torch.are_deterministic_algorithms_enabled()  # RLlib's seeding, without inductor
loaded = [m for m in ("torch._dynamo", "torch._inductor") if m in sys.modules]
assert not loaded, loaded
"""


def test_training_a_policy_keeps_torchs_compiler_unloaded(tmp_path):
    """Build, train, checkpoint and restore PPO and A2C in a fresh process: torch._dynamo and
    torch._inductor (about 1.2 s of imports per trial process) are never imported."""
    import subprocess
    import sys

    env = {**os.environ, "OMP_NUM_THREADS": "1", "RAY_USAGE_STATS_ENABLED": "0"}
    subprocess.run(
        [sys.executable, "-c", COLD_TRIAL, str(JOBS / "demo-toy.yaml"), str(tmp_path)],
        check=True,
        env=env,
        timeout=600,
    )


def test_eager_adam_steps_like_torchs_adam():
    from ctxtree.models.eager_torch import EagerAdam

    torch.manual_seed(0)
    a = torch.nn.Linear(4, 3)
    b = torch.nn.Linear(4, 3)
    b.load_state_dict(a.state_dict())
    opt_a = torch.optim.Adam(a.parameters(), lr=1e-2, foreach=True)
    opt_b = EagerAdam(b.parameters(), lr=1e-2, foreach=True)
    for step in range(5):
        x = torch.randn(8, 4, generator=torch.Generator().manual_seed(step))
        for model, opt in ((a, opt_a), (b, opt_b)):
            opt.zero_grad()
            model(x).pow(2).sum().backward()
            opt.step()
    for p, q in zip(a.parameters(), b.parameters(), strict=True):
        torch.testing.assert_close(p, q, rtol=0, atol=0)
