"""PPO and A2C with the runner and learner in one process share the module: same training."""

from __future__ import annotations

import pytest
import torch
from ray.rllib.algorithms.ppo import PPO as RLlibPPO
from ray.rllib.core import DEFAULT_MODULE_ID
from ray.rllib.env.env_runner_group import EnvRunnerGroup

from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import load_job
from ctxtree.models.in_process import LearnerModuleRunners, shares_learner_module
from ctxtree.training.algorithm import build_algorithm_config, train_policy, trained_steps_of

from conftest import JOBS


def _config(algorithm: str, **training):
    job = load_job(JOBS / "dummy-cartpole.yaml")
    if training:
        job = job.model_copy(update={"training": job.training.model_copy(update=training)})
    contexts = sample_contexts(job.contexts)
    return build_algorithm_config(job=job, contexts=contexts, algorithm=algorithm, seed=4)


def _learner_module(algo):
    return algo.learner_group._learner.module[DEFAULT_MODULE_ID]


@pytest.mark.parametrize("algorithm", ["ppo", "a2c"])
def test_sharing_the_module_trains_as_copying_the_weights_does(ray_local, algorithm):
    """The weight copies were exact and the deferred metrics are read by no update, so the
    actions, updates and F1's state moment are the same, tensor for tensor, and so are the
    iterations' env steps and trained steps; only the copies and reductions are gone."""
    states, histories, trained = [], [], []
    for shared in (True, False):
        config = _config(algorithm)
        if not shared:  # RLlib's own PPO class: the runner keeps its copy, synced per update
            config = config.copy(copy_frozen=False)
            config.algo_class = RLlibPPO
        algo = config.build_algo()
        try:
            runners = algo.env_runner_group
            assert isinstance(runners, LearnerModuleRunners) == shared
            assert (algo.env_runner.module is _learner_module(algo)) == shared
            histories.append(train_policy(algo, env_steps=3000).history)
            trained.append(trained_steps_of(algo.metrics.reduce()))
            module = _learner_module(algo)
            assert module.training, "sampling leaves the learner's module in training mode"
            states.append({k: v.clone() for k, v in module.state_dict().items()})
        finally:
            algo.stop()
    ours, theirs = states
    assert ours.keys() == theirs.keys()
    assert any(float(ours[k].abs().sum()) > 0 for k in ours if k.startswith("state_moment"))
    for key in ours:
        assert torch.equal(ours[key], theirs[key]), key
    steps = [[row["env_steps"] for row in history] for history in histories]
    assert steps[0] == steps[1]
    # 1000-step iterations: four 256-step A2C updates, or one 2000-step PPO update
    assert len(steps[0]) == {"a2c": 3, "ppo": 2}[algorithm]
    returns = [[row["return_mean"] for row in history] for history in histories]
    if algorithm == "ppo":  # one update per iteration: the same reduction of the same episodes
        assert returns[0] == returns[1]
    else:  # the mean over the iteration's episodes, not over the four updates' means
        assert all(1.0 <= r <= 200.0 for r in returns[0]), returns
    assert trained[0] == trained[1] > 0


def test_only_a_local_runner_with_a_local_learner_shares():
    assert shares_learner_module(_config("ppo"))
    assert not shares_learner_module(_config("ppo", num_env_runners=1))
    assert not shares_learner_module(_config("appo").learners(num_learners=1))


def test_appo_keeps_rllibs_runner_group(ray_local):
    """APPO's learner thread updates the module while the runner samples: no sharing."""
    algo = _config("appo").build_algo()
    try:
        assert type(algo.env_runner_group) is EnvRunnerGroup
        assert algo.env_runner.module is not _learner_module(algo)
    finally:
        algo.stop()
