"""Each env family is one FamilySpec: consistent, complete, and all a new family needs."""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np
import pytest

from ctxtree.config.defaults import ResolvedHyperparameters
from ctxtree.envs import OBS, ContextualEnv, env_config, make_env
from ctxtree.envs.contexts import sample_contexts
from ctxtree.envs.registry import vector_env_class
from ctxtree.envs.vector import ContextualVectorEnv
from ctxtree.families import FAMILIES, family_spec
from ctxtree.job import load_job, parse_job
from ctxtree.training.algorithm import build_algorithm_config, train_policy

from conftest import JOBS, feature, job_dict


def _contexts(family: str):
    """Three contexts of ``family``, its first parameter at its default."""
    name, param = next(iter(family_spec(family).parameters.items()))
    law = {"dist": "constant", "value": param.default}
    job = parse_job(job_dict(family, n=3, features=[feature(name, n=3, **law)]))
    return sample_contexts(job.contexts)


@pytest.mark.parametrize("family", list(FAMILIES))
def test_a_spec_is_consistent_with_its_env(family):
    spec = family_spec(family)
    assert spec.name == family
    for name, param in spec.parameters.items():
        assert not param.violates(param.default), name
    hyper = {f.name for f in fields(ResolvedHyperparameters)}
    for algo, values in spec.training_defaults.items():
        assert set(values) <= hyper, (algo, set(values) - hyper)
    contexts = _contexts(family)
    env = make_env(env_config(family=family, contexts=contexts))
    assert isinstance(env, ContextualEnv)
    obs, _ = env.reset(seed=0)
    if spec.obs_scale is not None:
        assert len(spec.obs_scale) == obs[OBS].shape[0]
    vector_cls = vector_env_class(family)
    if vector_cls is not None:
        assert issubclass(vector_cls, ContextualVectorEnv) and vector_cls.family == family
        vector = vector_cls(contexts=contexts, num_envs=2)
        assert vector.single_observation_space == env.observation_space
        assert vector.max_episode_steps == spec.episode_steps


@pytest.mark.parametrize("family", ["pendulum", "mountain_car_continuous"])
def test_an_episode_lasts_the_specs_cap(family):
    """Families whose random play never ends early run exactly ``episode_steps``."""
    env = make_env(env_config(family=family, contexts=_contexts(family)))
    env.reset(seed=1)
    env.action_space.seed(1)
    steps, done = 0, False
    while not done:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        steps, done = steps + 1, terminated or truncated
    assert steps == family_spec(family).episode_steps


def test_a_family_added_in_one_file_trains(ray_local):
    """The worked example (continuous Mountain Car: a spec, no env code) trains with PPO on
    the generic CARL adapter in a SyncVectorEnv, and its power parameter reaches CARL."""
    job = load_job(JOBS / "mountain-car-continuous.yaml")
    contexts = sample_contexts(job.contexts)
    env = make_env(env_config(family="mountain_car_continuous", contexts=contexts))
    env.reset(seed=0, options={"context_id": 30})
    assert env.simulator.power == pytest.approx(contexts.params_of(30)["power"])
    assert vector_env_class("mountain_car_continuous") is None
    algo = build_algorithm_config(job=job, contexts=contexts, architecture="f1").build_algo()
    try:
        result = train_policy(algo, env_steps=4000)
    finally:
        algo.stop()
    assert result.env_steps >= 4000 and result.iterations >= 2
    assert math.isfinite(result.return_mean) and np.isfinite(result.return_mean)
