"""The bulk env runner: RLlib episode chunks that add up, continue, and carry what PPO needs
(for learners that take episodes; ctxtree's PPO and A2C take arrays: test_array_rollout.py)."""

from __future__ import annotations

import numpy as np
import pytest
from ray.rllib.core.columns import Columns
from ray.rllib.utils.metrics import EPISODE_RETURN_MEAN

from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import load_job
from ctxtree.models.learners import PPOLearner
from ctxtree.training.algorithm import build_algorithm_config
from ctxtree.training.env_runner import BulkEnvRunner

from conftest import JOBS


class EpisodeLearner(PPOLearner):
    """ctxtree's PPO learner, taking episodes (as APPO's does) rather than array rollouts."""

    takes_array_rollouts = False


@pytest.fixture(scope="module")
def runner(ray_local):
    job = load_job(JOBS / "dummy-cartpole.yaml")
    config = build_algorithm_config(job=job, contexts=sample_contexts(job.contexts))
    algo = config.learners(learner_class=EpisodeLearner).build_algo()
    yield algo.env_runner
    algo.stop()


def test_chunks_add_up_continue_and_end_like_cartpole_episodes(runner):
    assert isinstance(runner, BulkEnvRunner)
    ongoing: dict[str, int] = {}  # episode id -> t where its last chunk ended
    full: dict[str, float] = {}  # episode id -> return so far
    finished = []
    for _ in range(4):
        episodes = runner.sample(num_timesteps=600, explore=True)
        steps = sum(len(e) for e in episodes)
        assert 600 <= steps < 600 + runner.num_envs
        for e in episodes:
            assert len(e.observations) == len(e) + 1 and len(e.actions) == len(e)
            logp = e.get_extra_model_outputs(Columns.ACTION_LOGP)
            assert len(logp) == len(e) and np.all(logp <= 0)
            assert np.all(e.get_rewards() == 1.0)  # CartPole pays 1 per step
            if e.id_ in ongoing:
                assert e.t_started == ongoing.pop(e.id_)  # a continuation chunk
            else:
                assert e.t_started == 0
            full[e.id_] = full.get(e.id_, 0.0) + float(e.get_return())
            if e.is_done:
                finished.append(full.pop(e.id_))
            else:
                ongoing[e.id_] = e.t
        assert len(ongoing) <= runner.num_envs
    assert len(finished) > 20
    smoothed = runner.metrics.peek(EPISODE_RETURN_MEAN)  # over the last 20 episodes
    assert float(smoothed) == pytest.approx(float(np.mean(finished[-20:])))


def test_training_seeds_do_not_share_sub_env_streams(ray_local):
    """RLlib's seed + worker and gymnasium's seed + i would give seeds 0 and 1 the same
    context draws on 15 of 16 sub-envs; each (seed, runner) now gets its own streams."""
    rows, seeds = [], []
    for seed in (0, 1):
        job = load_job(JOBS / "dummy-cartpole.yaml", overrides=[f"training.seed={seed}"])
        config = build_algorithm_config(job=job, contexts=sample_contexts(job.contexts))
        algo = config.build_algo()
        runner = algo.env_runner
        seeds.append(runner._env_seeds())
        runner.sample(num_timesteps=runner.num_envs, explore=True)
        rows.append(np.array(runner.env.unwrapped.rows))
        algo.stop()
    assert len(set(seeds[0]) | set(seeds[1])) == 2 * len(seeds[0])
    assert not np.array_equal(rows[0][1:], rows[1][:-1])  # no shifted copy
    assert np.mean(rows[0] == rows[1]) < 0.5
