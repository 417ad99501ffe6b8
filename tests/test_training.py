"""Real RLlib training: PPO with F1 on contextual CartPole, checkpoints, greedy evaluation."""

from __future__ import annotations

import numpy as np
import pytest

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
