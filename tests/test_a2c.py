"""A2C on the new API stack: its loss, one gradient step per batch, its constraints."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from ray.rllib.core import DEFAULT_MODULE_ID
from ray.rllib.core.columns import Columns
from ray.rllib.core.learner.training_data import TrainingData
from ray.rllib.evaluation.postprocessing import Postprocessing

from ctxtree.envs import CONTEXT, OBS, env_config, make_env
from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import load_job
from ctxtree.models.a2c import A2C, A2CConfig
from ctxtree.training.algorithm import build_algorithm_config, train_policy, trained_steps_of

from conftest import JOBS


def _config(ray_local, algorithm: str = "a2c"):
    """The dummy-cartpole job, its contexts and an algorithm config (Ray must be up)."""
    job = load_job(JOBS / "dummy-cartpole.yaml")
    contexts = sample_contexts(job.contexts)
    return job, contexts, build_algorithm_config(job=job, contexts=contexts, algorithm=algorithm)


def test_a2c_loss_is_the_textbook_loss(ray_local):
    _, contexts, config = _config(ray_local)
    env = make_env(env_config(family="cartpole", contexts=contexts))
    learner = config.build_learner(env=env)
    module = learner.module[DEFAULT_MODULE_ID].unwrapped()
    rng = np.random.default_rng(0)
    obs = [env.reset(seed=i)[0] for i in range(32)]
    batch = {
        Columns.OBS: {
            OBS: torch.as_tensor(np.stack([o[OBS] for o in obs])),
            CONTEXT: torch.as_tensor(np.stack([o[CONTEXT] for o in obs])),
        },
        Columns.ACTIONS: torch.as_tensor(rng.integers(0, 2, 32)),
        Postprocessing.ADVANTAGES: torch.as_tensor(rng.normal(size=32), dtype=torch.float32),
        Postprocessing.VALUE_TARGETS: torch.as_tensor(rng.normal(size=32), dtype=torch.float32),
    }
    fwd = module.forward_train(batch)
    loss = learner.compute_loss_for_module(
        module_id=DEFAULT_MODULE_ID, config=config, batch=batch, fwd_out=fwd
    )
    dist = torch.distributions.Categorical(logits=fwd[Columns.ACTION_DIST_INPUTS])
    values = module.compute_values(batch)
    expected = (
        -(dist.log_prob(batch[Columns.ACTIONS]) * batch[Postprocessing.ADVANTAGES]).mean()
        + config.vf_loss_coeff * ((values - batch[Postprocessing.VALUE_TARGETS]) ** 2).mean()
        - config.entropy_coeff * dist.entropy().mean()
    )
    torch.testing.assert_close(loss, expected)


def test_a2c_without_standardising_uses_the_advantages_as_computed(ray_local):
    """GAE's connector standardises its advantages over the whole batch (bootstrap rows
    included); before that they are V_target - V(s, c) with the weights the one update step
    starts from, so ``standardize_advantages: false`` takes them from the targets."""
    _, _, config = _config(ray_local)
    algo = config.build_algo()
    try:
        learner = algo.learner_group._learner
        sampled = algo.env_runner.sample(num_timesteps=256)  # an array rollout
        batch = learner._make_batch_if_necessary(TrainingData(episodes=sampled))
        batch = batch.policy_batches[DEFAULT_MODULE_ID]
        module = learner.module[DEFAULT_MODULE_ID].unwrapped()
        with torch.no_grad():
            raw = batch[Postprocessing.VALUE_TARGETS] - module.compute_values(batch)
        mask = batch[Columns.LOSS_MASK]
        standardised = (raw - raw.mean()) / raw.std(unbiased=False)
        torch.testing.assert_close(
            standardised[mask], batch[Postprocessing.ADVANTAGES][mask], atol=1e-5, rtol=0
        )
        config.standardize_advantages = False
        fwd = module.forward_train(batch)
        loss = learner.compute_loss_for_module(
            module_id=DEFAULT_MODULE_ID, config=config, batch=batch, fwd_out=fwd
        )
        dist = torch.distributions.Categorical(logits=fwd[Columns.ACTION_DIST_INPUTS])
        values = module.compute_values(batch)
        targets = batch[Postprocessing.VALUE_TARGETS]
        expected = (
            -(dist.log_prob(batch[Columns.ACTIONS]) * raw.detach())[mask].mean()
            + config.vf_loss_coeff * ((values - targets) ** 2)[mask].mean()
            - config.entropy_coeff * dist.entropy()[mask].mean()
        )
        torch.testing.assert_close(loss, expected)
    finally:
        algo.stop()


def test_a2c_takes_one_step_per_batch_where_ppo_takes_many(ray_local):
    for name, passes in (("a2c", 1), ("ppo", 10)):
        _, _, config = _config(ray_local, name)
        config.reporting(min_sample_timesteps_per_iteration=0)  # one training step per train()
        algo = config.build_algo()
        try:
            result = algo.train()
            # the train batch: sampled steps plus one bootstrap step per episode chunk
            batch = result["learners"]["__all_modules__"][
                "learner_connector_sum_episodes_length_out"
            ]
            # PPO trains ceil(epochs * batch / minibatch) whole minibatches (RLlib's cyclic
            # plan), up to one minibatch (512 rows on CartPole) more than epochs * batch
            assert trained_steps_of(result) == pytest.approx(passes * batch, rel=0.03), name
        finally:
            algo.stop()
    assert isinstance(_config(ray_local)[2].build_algo(), A2C)


def test_a2c_refuses_epochs_minibatches_and_kl():
    for bad in ({"num_epochs": 3}, {"minibatch_size": 32}, {"use_kl_loss": True}):
        config = A2CConfig().environment("CartPole-v1").training(train_batch_size=128, **bad)
        with pytest.raises(ValueError, match="A2C"):
            config.validate()


def test_same_seed_same_training_run(ray_local):
    job = load_job(JOBS / "demo-toy.yaml")
    contexts = sample_contexts(job.contexts)
    histories = []
    for _ in range(2):
        algo = build_algorithm_config(job=job, contexts=contexts, algorithm="a2c").build_algo()
        try:
            histories.append([r["return_mean"] for r in train_policy(algo, env_steps=600).history])
        finally:
            algo.stop()
    assert histories[0] == histories[1]
