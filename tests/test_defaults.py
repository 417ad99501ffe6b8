"""ctxtree's hyperparameter defaults: most general first, the job's own values last."""

from __future__ import annotations

from dataclasses import replace

import pytest

from ctxtree.config import ConfigError
from ctxtree.config.defaults import DEFAULTS, resolve_hyperparameters
from ctxtree.config.training import Hyperparameters, TrainingConfig
from ctxtree.envs.contexts import sample_contexts
from ctxtree.families import family_spec
from ctxtree.job import parse_job
from ctxtree.training.algorithm import appo_minibatches, build_algorithm_config

from conftest import job_dict


def test_family_and_algorithm_entries_override_the_general_ones():
    pendulum_defaults = family_spec("pendulum").training_defaults
    ppo = resolve_hyperparameters(TrainingConfig(algorithm="ppo"), "asset_allocation")
    assert ppo.minibatch_size == DEFAULTS["*"]["minibatch_size"]
    assert ppo.num_envs_per_env_runner == DEFAULTS["*"]["num_envs_per_env_runner"]
    cartpole = resolve_hyperparameters(TrainingConfig(algorithm="ppo"), "cartpole")
    assert (
        cartpole.minibatch_size
        == family_spec("cartpole").training_defaults["ppo"]["minibatch_size"]
    )
    pendulum = resolve_hyperparameters(TrainingConfig(algorithm="ppo"), "pendulum")
    assert pendulum.minibatch_size == pendulum_defaults["ppo"]["minibatch_size"]
    assert pendulum.gamma == pendulum_defaults["ppo"]["gamma"]  # (pendulum, ppo) last
    appo = resolve_hyperparameters(TrainingConfig(algorithm="appo"), "pendulum")
    # (pendulum, appo) beats (pendulum, *), which beats (*, appo): the whole batch
    assert appo.minibatch_size == pendulum_defaults["appo"]["minibatch_size"]
    assert pendulum_defaults["*"]["minibatch_size"] != appo.minibatch_size
    toy_appo = resolve_hyperparameters(TrainingConfig(algorithm="appo"), "toy")  # (toy, *)
    assert toy_appo.minibatch_size == family_spec("toy").training_defaults["*"]["minibatch_size"]
    whole = resolve_hyperparameters(TrainingConfig(algorithm="appo"), "cartpole")
    assert whole.minibatch_size is None and DEFAULTS["*"]["minibatch_size"] is not None
    a2c = resolve_hyperparameters(TrainingConfig(algorithm="a2c"), "cartpole")
    assert a2c.lr == DEFAULTS["a2c"]["lr"] and a2c.minibatch_size is None
    assert a2c.num_epochs == 1
    assert a2c.lambda_ == DEFAULTS["a2c"]["lambda_"]  # (*, a2c) beats (*, *)
    a2c_pendulum = resolve_hyperparameters(TrainingConfig(algorithm="a2c"), "pendulum")
    # (pendulum, a2c) beats (pendulum, *), which beats (*, a2c)
    assert a2c_pendulum.lambda_ == pendulum_defaults["a2c"]["lambda_"] != DEFAULTS["a2c"]["lambda_"]
    assert (
        a2c_pendulum.gamma == pendulum_defaults["a2c"]["gamma"] != pendulum_defaults["*"]["gamma"]
    )


def test_the_jobs_values_win():
    training = TrainingConfig(
        algorithm="ppo",
        num_envs_per_env_runner=3,
        common=Hyperparameters(lr=1e-2, minibatch_size=100),
        ppo=Hyperparameters(minibatch_size=50),
    )
    hyper = resolve_hyperparameters(training, "pendulum")
    assert (hyper.num_envs_per_env_runner, hyper.lr, hyper.minibatch_size) == (3, 1e-2, 50)


def test_a2c_refuses_epochs_and_minibatches_in_the_job():
    for name in ("num_epochs", "minibatch_size"):
        with pytest.raises(ConfigError, match=rf"training\.a2c\.{name}"):
            parse_job({**job_dict(), "training": {"a2c": {name: 4}}})
    common = parse_job({**job_dict(), "training": {"common": {"num_epochs": 4}}})
    a2c = common.training.model_copy(update={"algorithm": "a2c"})
    assert resolve_hyperparameters(a2c, "pendulum").num_epochs == 1  # common.* is PPO/APPO's


def test_only_a2c_chooses_whether_its_advantages_are_standardised():
    """PPO's advantages are always standardised (RLlib's GAE), APPO's never (V-trace); A2C's
    as its defaults or the job say, and only ``training.a2c`` may say it."""
    for algo, expected in (("ppo", True), ("appo", False)):
        assert (
            resolve_hyperparameters(
                TrainingConfig(algorithm=algo), "cartpole"
            ).standardize_advantages
            is expected
        )
    job = parse_job({**job_dict(), "training": {"a2c": {"standardize_advantages": False}}})
    a2c = job.training.model_copy(update={"algorithm": "a2c"})
    assert resolve_hyperparameters(a2c, "cartpole").standardize_advantages is False
    with pytest.raises(ConfigError, match=r"training\.common\.standardize_advantages"):
        parse_job({**job_dict(), "training": {"common": {"standardize_advantages": False}}})


def test_appo_minibatches_are_whole_rollout_fragments_that_rllib_accepts():
    """APPO's minibatch size reaches RLlib rounded down to whole fragments (V-trace runs along
    each), at least one fragment and at most the whole batch; RLlib validates the config."""
    job = parse_job(
        {
            **job_dict(),
            "training": {
                "algorithm": "appo",
                "num_envs_per_env_runner": 16,
                "appo": {"train_batch_size": 2000, "minibatch_size": 300},
            },
        }
    )
    hyper = resolve_hyperparameters(job.training, job.env.family)
    assert appo_minibatches(hyper, num_env_runners=0) == (125, 250)
    assert appo_minibatches(hyper, num_env_runners=2) == (62, 248)
    small = replace(hyper, minibatch_size=10)
    assert appo_minibatches(small, num_env_runners=0) == (125, 125)
    big = replace(hyper, minibatch_size=10_000)
    assert appo_minibatches(big, num_env_runners=0) == (125, 2000)
    config = build_algorithm_config(job=job, contexts=sample_contexts(job.contexts))
    config.validate()
    assert (config.rollout_fragment_length, config.minibatch_size) == (125, 250)
    assert config.num_epochs == hyper.num_epochs
