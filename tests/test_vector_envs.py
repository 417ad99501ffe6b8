"""The numpy vector envs reproduce CARL's single envs: same contexts, states, rewards, ends."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from ctxtree.envs import CONTEXT, OBS, env_config, make_env, make_vector_env
from ctxtree.envs.contexts import sample_contexts
from ctxtree.envs.registry import vector_env_class
from ctxtree.envs.vector import ContextualVectorEnv
from ctxtree.job import load_job

from conftest import JOBS

CASES = [
    ("dummy-pendulum", 300),  # 200-step episodes: one autoreset per sub-env
    ("dummy-cartpole", 300),  # random play ends episodes after ~20 steps
    ("dummy-acrobot", 700),  # 500-step time limit
    ("transformation-cartpole", 200),
]


def _pair(job_name: str, num_envs: int):
    job = load_job(JOBS / f"{job_name}.yaml")
    contexts = sample_contexts(job.contexts)
    cfg = env_config(
        family=job.env.family, contexts=contexts, max_episode_steps=job.env.max_episode_steps
    )
    single = gym.vector.SyncVectorEnv([lambda: make_env(cfg) for _ in range(num_envs)])
    return single, make_vector_env({**cfg, "num_envs": num_envs})


@pytest.mark.parametrize(("job_name", "steps"), CASES)
def test_vector_env_steps_like_the_carl_envs(job_name, steps):
    single, vector = _pair(job_name, num_envs=6)
    assert isinstance(vector, ContextualVectorEnv)
    assert vector.single_observation_space == single.single_observation_space
    assert vector.single_action_space == single.single_action_space
    vector.action_space.seed(7)
    obs_a, _ = single.reset(seed=123)
    obs_b, _ = vector.reset(seed=123)
    ends = 0
    for t in range(steps):
        np.testing.assert_array_equal(obs_a[CONTEXT], obs_b[CONTEXT], err_msg=f"step {t}")
        np.testing.assert_allclose(obs_a[OBS], obs_b[OBS], atol=1e-6, err_msg=f"step {t}")
        action = vector.action_space.sample()
        obs_a, r_a, term_a, trunc_a, _ = single.step(action)
        obs_b, r_b, term_b, trunc_b, _ = vector.step(action)
        np.testing.assert_allclose(r_a, r_b, atol=1e-6, err_msg=f"step {t}")
        np.testing.assert_array_equal(term_a, term_b, err_msg=f"step {t}")
        np.testing.assert_array_equal(trunc_a, trunc_b, err_msg=f"step {t}")
        ends += int(np.sum(term_a | trunc_a))
    assert ends >= 6  # every sub-env finished an episode and was reset by the next step


def test_an_unseeded_reset_continues_each_sub_envs_streams():
    single, vector = _pair("dummy-cartpole", num_envs=3)
    single.reset(seed=5)
    vector.reset(seed=5)
    a, _ = single.reset()
    b, _ = vector.reset()
    np.testing.assert_array_equal(a[CONTEXT], b[CONTEXT])
    np.testing.assert_allclose(a[OBS], b[OBS], atol=1e-6)


def test_families_without_a_vector_env_get_gymnasiums_sync_vector_env():
    job = load_job(JOBS / "demo-toy.yaml")
    cfg = env_config(family="toy", contexts=sample_contexts(job.contexts))
    env = make_vector_env({**cfg, "num_envs": 2})
    assert isinstance(env, gym.vector.SyncVectorEnv) and env.num_envs == 2


@pytest.mark.parametrize(("job_name", "steps"), CASES[:3])
def test_same_step_autoreset_steps_like_gymnasiums_same_step_mode(job_name, steps):
    """Same-step mode (SB3's): an ended sub-env starts anew within the step; its last
    observation is in infos, as gymnasium's SyncVectorEnv of the single envs gives it."""
    job = load_job(JOBS / f"{job_name}.yaml")
    contexts = sample_contexts(job.contexts)
    cfg = env_config(
        family=job.env.family, contexts=contexts, max_episode_steps=job.env.max_episode_steps
    )
    mode = gym.vector.AutoresetMode.SAME_STEP
    single = gym.vector.SyncVectorEnv(
        [lambda: make_env(cfg) for _ in range(4)], autoreset_mode=mode
    )
    vector_cls = vector_env_class(job.env.family)
    assert vector_cls is not None
    vector = vector_cls(
        contexts=contexts,
        num_envs=4,
        max_episode_steps=job.env.max_episode_steps,
        autoreset_mode=mode,
    )
    obs_a, _ = single.reset(seed=9)
    obs_b, _ = vector.reset(seed=9)
    vector.action_space.seed(3)
    ended = 0
    for t in range(steps):
        action = vector.action_space.sample()
        obs_a, r_a, term_a, trunc_a, info_a = single.step(action)
        obs_b, r_b, term_b, trunc_b, info_b = vector.step(action)
        np.testing.assert_allclose(r_a, r_b, atol=1e-6, err_msg=f"step {t}")
        np.testing.assert_array_equal(term_a | trunc_a, term_b | trunc_b, err_msg=f"step {t}")
        np.testing.assert_array_equal(obs_a[CONTEXT], obs_b[CONTEXT], err_msg=f"step {t}")
        np.testing.assert_allclose(obs_a[OBS], obs_b[OBS], atol=1e-6, err_msg=f"step {t}")
        for i in np.flatnonzero(term_a | trunc_a):
            ended += 1
            assert info_b["_final_obs"][i]
            last = info_a["final_obs"][i]
            np.testing.assert_allclose(last[OBS], info_b["final_obs"][OBS][i], atol=1e-6)
            np.testing.assert_array_equal(last[CONTEXT], info_b["final_obs"][CONTEXT][i])
    assert ended >= 4


def test_acrobot_steps_as_gymnasiums_acrobot_from_any_state():
    """One step of every sub-env from random states and contexts equals gymnasium's Acrobot
    with that sub-env's parameters (the vector env caches the context terms of ``_dsdt``)."""
    from gymnasium.envs.classic_control.acrobot import AcrobotEnv

    job = load_job(JOBS / "transformation-acrobot-mass.yaml")
    cfg = env_config(family=job.env.family, contexts=sample_contexts(job.contexts))
    vector = make_vector_env({**cfg, "num_envs": 16})
    assert isinstance(vector, ContextualVectorEnv)
    vector.reset(seed=0)
    rng = np.random.default_rng(0)
    names = ("LINK_MASS_1", "LINK_MASS_2", "LINK_LENGTH_1", "LINK_COM_POS_1", "LINK_COM_POS_2")
    for trial in range(20):
        vector.rows[:] = rng.integers(len(vector.contexts), size=16)
        vector._on_contexts_changed()
        limits = [np.pi, np.pi, 4 * np.pi, 9 * np.pi]
        start = rng.uniform(-1, 1, size=(16, 4)) * limits
        vector.state = start.copy()
        vector._done[:] = False  # no sub-env restarts in this step (next-step autoreset)
        actions = rng.integers(3, size=16)
        vector.step(actions)
        for i in range(16):
            single = AcrobotEnv()
            for name in (*names, "LINK_MOI"):
                setattr(single, name, float(vector.param(name)[i]))
            single.state = start[i].copy()
            single.step(int(actions[i]))
            np.testing.assert_allclose(
                vector.state[i], single.state, rtol=1e-12, atol=1e-12, err_msg=f"{trial}/{i}"
            )
    assert len({float(m) for m in vector.param("LINK_MASS_2")}) > 1  # contexts differ
