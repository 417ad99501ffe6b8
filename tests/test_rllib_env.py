"""The contextual envs run inside a real RLlib EnvRunner (registered with ray.tune)."""

from __future__ import annotations

import pytest

from ctxtree.envs import env_config, register_envs
from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import load_job

from conftest import JOBS


@pytest.mark.parametrize(
    "job",
    [
        "dummy-pendulum",
        "dummy-cartpole",
        "dummy-acrobot",
        "contextual-asset-allocation",
        "demo-toy",
    ],
)
def test_env_runner_samples_contextual_episodes(job):
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.connectors.env_to_module import FlattenObservations
    from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner

    cfg = load_job(JOBS / f"{job}.yaml")
    contexts = sample_contexts(cfg.contexts)
    config = (
        PPOConfig()
        .environment(
            register_envs(),
            env_config=env_config(
                family=cfg.env.family,
                contexts=contexts,
                max_episode_steps=cfg.env.max_episode_steps,
            ),
        )
        .env_runners(
            num_envs_per_env_runner=2,
            env_to_module_connector=lambda env, spaces=None, device=None: FlattenObservations(),
        )
        .debugging(seed=0)
    )
    runner = SingleAgentEnvRunner(config=config)
    try:
        episodes = runner.sample(num_timesteps=400, random_actions=True)
        assert sum(len(e) for e in episodes) >= 400
        ids = {info["context_id"] for e in episodes for info in e.get_infos()}
        assert ids <= set(contexts.ids.tolist()) and len(ids) >= 2
    finally:
        runner.stop()
