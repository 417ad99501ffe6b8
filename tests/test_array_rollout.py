"""PPO and A2C train on array rollouts: the batch is RLlib's own, bit for bit, without episodes."""

from __future__ import annotations

import pytest
import torch
from ray.rllib.core.rl_module.multi_rl_module import MultiRLModule

from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import load_job
from ctxtree.models.a2c import A2CTorchLearner
from ctxtree.models.array_rollout import ArrayRollout, train_batch
from ctxtree.training import env_runner
from ctxtree.training.algorithm import build_algorithm_config, train_policy

from conftest import JOBS


def _algo(family: str, algorithm: str, learner_class: type | None = None):
    job = load_job(JOBS / f"dummy-{family}.yaml")
    config = build_algorithm_config(
        job=job, contexts=sample_contexts(job.contexts), algorithm=algorithm, seed=3
    )
    if learner_class is not None:
        config.learners(learner_class=learner_class)
    return config.build_algo()


def _connector_and_array_batches(algo, steps: int) -> tuple[dict, dict, int, int]:
    """One chunk of samples as RLlib's learner connector batches its episodes, and as
    :func:`train_batch` batches its arrays; its episode segments and env steps."""
    learner, runner = algo.learner_group._learner, algo.env_runner
    chunk, ts = runner._bulk_steps(steps, True)
    obs, arrays = runner._arrays(chunk, True)
    segments = env_runner._segments(arrays)
    rollout = runner._rollout(obs, arrays, segments, ts)
    episodes = []
    for seg in segments:
        episodes.append(runner._episode(obs, arrays, seg))
        runner._advance(seg, arrays)
    module = learner.module
    assert isinstance(module, MultiRLModule)
    ours = train_batch(
        [rollout],
        module=module["default_policy"].unwrapped(),
        gamma=algo.config.gamma,
        lambda_=algo.config.lambda_,
    )
    theirs = learner._learner_connector(
        rl_module=module, batch={}, episodes=episodes, shared_data={}, metrics=learner.metrics
    )["default_policy"]
    return theirs, ours, len(segments), ts


def _flat(batch: dict) -> dict[str, torch.Tensor]:
    out = {}
    for key, column in batch.items():
        for sub, value in column.items() if isinstance(column, dict) else [("", column)]:
            out[f"{key}/{sub}"] = torch.as_tensor(value)
    return out


@pytest.mark.parametrize(
    ("family", "algorithm", "steps"),
    [("cartpole", "ppo", 2000), ("pendulum", "a2c", 256), ("acrobot", "a2c", 256)],
)
def test_the_array_batch_is_the_learner_connectors_batch(ray_local, family, algorithm, steps):
    """Same rows in the same order (bootstrap rows included), same dtypes, same values: also
    the GAE advantages and value targets. CartPole's chunks end episodes inside them."""
    algo = _algo(family, algorithm)
    try:
        algo.env_runner.sample(num_timesteps=1, explore=True)  # the vector env's reset
        for _ in range(3):
            theirs, ours, segments, ts = _connector_and_array_batches(algo, steps)
            theirs, ours = _flat(theirs), _flat(ours)
            assert theirs.keys() == ours.keys()
            for key, value in theirs.items():
                assert value.dtype == ours[key].dtype, key
                assert torch.equal(value, ours[key]), key
            assert len(theirs["loss_mask/"]) == ts + segments  # one bootstrap row each
    finally:
        algo.stop()
    if family == "cartpole":
        assert segments > 16  # episodes ended inside the chunk (16 env copies)


class EpisodeA2CLearner(A2CTorchLearner):
    """ctxtree's A2C learner fed episodes through RLlib's learner connector."""

    takes_array_rollouts = False


def test_training_on_arrays_equals_training_on_episodes(ray_local):
    runs = []
    for learner_class in (None, EpisodeA2CLearner):
        algo = _algo("cartpole", "a2c", learner_class)
        try:
            sampled = algo.env_runner.sample(num_timesteps=64, explore=True)
            arrays = learner_class is None
            assert all(isinstance(s, ArrayRollout) for s in sampled) == arrays
            result = train_policy(algo, env_steps=3000)
            weights = algo.get_module().state_dict()
            runs.append((result.env_steps, result.return_mean, weights))
        finally:
            algo.stop()
    (steps, ret, weights), (steps2, ret2, weights2) = runs
    assert (steps, ret) == (steps2, ret2)
    assert weights.keys() == weights2.keys()
    assert all(torch.equal(weights[k], weights2[k]) for k in weights)
