"""An RLlib env runner that samples a vector env in bulk and builds its episodes at the end.

RLlib's ``SingleAgentEnvRunner`` runs its env-to-module and module-to-env connector pipelines
and updates one episode object per sub-env at every vector step; on ctxtree's small networks
and numpy envs that bookkeeping, not the env or the forward pass, was most of the sampling
time. :class:`BulkEnvRunner` keeps RLlib's env runner (weights sync, metrics, evaluation,
checkpoints) and replaces only the timestep-sampling loop: per vector step one batched
forward pass, one action draw from the module's own distribution (the draws RLlib's
``GetActions`` connector makes, so the same seed draws the same actions:
:mod:`ctxtree.training.action_draws`), the
Box-action unsquashing of ``NormalizeAndClipActions``, and one ``env.step``; the steps land
in preallocated arrays and become ``SingleAgentEpisode`` chunks once per ``sample()``.

It applies to jobs without custom connectors (ctxtree's own) and to vector envs with
next-step autoreset (every ctxtree env). Sampling whole episodes (``evaluate()``) and random
actions go through RLlib's own loop.
"""

from __future__ import annotations

import time
import uuid
from dataclasses import dataclass, field
from typing import Any, cast

import gymnasium as gym
import numpy as np
import torch
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.rl_module import RLModule
from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner
from ray.rllib.env.single_agent_episode import SingleAgentEpisode
from ray.rllib.env.utils.infinite_lookback_buffer import InfiniteLookbackBuffer
from ray.rllib.utils.annotations import override
from ray.rllib.utils.metrics import WEIGHTS_SEQ_NO

from ctxtree.training.action_draws import log_probs, sample_actions


@dataclass
class _Chunk:
    """One ``sample()`` call's steps, as arrays over (step, sub-env)."""

    obs: list[dict[str, np.ndarray]] = field(default_factory=list)
    restart: list[np.ndarray] = field(default_factory=list)
    """Per step: the sub-envs this step restarted (next-step autoreset; no env step)."""
    actions: list[np.ndarray] = field(default_factory=list)
    dist_inputs: list[np.ndarray] = field(default_factory=list)
    rewards: list[np.ndarray] = field(default_factory=list)
    terminated: list[np.ndarray] = field(default_factory=list)
    truncated: list[np.ndarray] = field(default_factory=list)


@dataclass
class _Running:
    """What an ongoing episode of one sub-env carries from chunk to chunk."""

    episode_id: str
    t_started: int = 0
    length: int = 0
    ret: float = 0.0
    start_time: float = field(default_factory=time.perf_counter)


class BulkEnvRunner(SingleAgentEnvRunner):
    """``SingleAgentEnvRunner`` whose timestep sampling runs in bulk (see module docstring)."""

    @override(SingleAgentEnvRunner)
    def _sample(
        self,
        *,
        num_timesteps: int | None = None,
        num_episodes: int | None = None,
        explore: bool,
        random_actions: bool = False,
        force_reset: bool = False,
    ) -> list[SingleAgentEpisode]:
        if num_timesteps is None or random_actions or self.module is None:
            return super()._sample(
                num_timesteps=num_timesteps,
                num_episodes=num_episodes,
                explore=explore,
                random_actions=random_actions,
                force_reset=force_reset,
            )
        if force_reset or self._needs_initial_reset or not hasattr(self, "_bulk_obs"):
            self._bulk_reset()
        # Left in eval mode, RLlib's per-step forward_exploration (eval, forward, restore the
        # mode) switches nothing (ContextualModule.train skips a switch to the current mode).
        cast(torch.nn.Module, self.module).eval()
        chunk, ts = self._bulk_steps(num_timesteps, explore)
        episodes, done = self._episodes(chunk, explore)
        self._log_env_steps(metric=self._metrics_num_env_steps_sampled, num_steps=ts)
        self._increase_sampled_metrics(ts, done)
        return episodes

    def _env_seeds(self) -> list[int] | None:
        """One seed per sub-env, independent across training seeds and runners.

        RLlib seeds a runner's vector env with ``seed + worker_index`` and gymnasium gives
        sub-env i ``seed + i``, so training seeds s and s + 1 would share all but one
        sub-env stream (the same context draws and initial states), and runs of different
        seeds would not be independent.
        """
        if self._seed is None:
            return None
        runner = [cast(int, self.config.seed), self.worker_index or 0]
        runner.append(int(self.config.in_evaluation))
        return [int(s) for s in np.random.SeedSequence(runner).generate_state(self.num_envs)]

    def _bulk_reset(self) -> None:
        seeds = self._env_seeds() if self._needs_initial_reset else None
        obs, _ = self._try_env_reset(seed=cast(Any, seeds))  # a vector env takes a list
        self._needs_initial_reset = False
        self._bulk_obs = obs
        self._restarting = np.zeros(self.num_envs, dtype=bool)
        self._running = [_Running(_new_id()) for _ in range(self.num_envs)]

    @property
    def _vector_env(self) -> gym.vector.VectorEnv:
        assert self.env is not None, "make_env() runs in the env runner's constructor"
        return self.env

    @torch.no_grad()
    def _act(self, obs: dict[str, np.ndarray], explore: bool, t: int) -> tuple[np.ndarray, ...]:
        """Actions and distribution inputs for one vector step."""
        module = cast(RLModule, self.module)
        batch = {Columns.OBS: {k: torch.from_numpy(np.asarray(v)) for k, v in obs.items()}}
        if explore:
            inputs = module.forward_exploration(batch, t=t)[Columns.ACTION_DIST_INPUTS]
            actions = sample_actions(module.get_exploration_action_dist_cls(), inputs)
            return actions.numpy(), inputs.numpy()
        inputs = module.forward_inference(batch)[Columns.ACTION_DIST_INPUTS]
        dist = module.get_inference_action_dist_cls().from_logits(inputs).to_deterministic()
        actions = cast(torch.Tensor, dist.sample())
        return actions.numpy(), inputs.numpy()

    def _for_env(self, actions: np.ndarray) -> np.ndarray:
        """RLlib's ``NormalizeAndClipActions`` (unsquash from [-1, 1]) for Box actions."""
        space = self._vector_env.single_action_space
        if (
            self.config.normalize_actions
            and isinstance(space, gym.spaces.Box)
            and np.all(space.bounded_below)
            and np.all(space.bounded_above)
        ):
            squashed = space.low + (actions + 1.0) * (space.high - space.low) / 2.0
            return np.clip(squashed, space.low, space.high)
        if self.config.clip_actions and isinstance(space, gym.spaces.Box):
            return np.clip(actions, space.low, space.high)
        return actions

    def _bulk_steps(self, num_timesteps: int, explore: bool) -> tuple[_Chunk, int]:
        """Step the vector env until ``num_timesteps`` real steps (resets do not count)."""
        chunk, ts = _Chunk(obs=[self._bulk_obs]), 0
        restarting = self._restarting
        lifetime = self.num_env_steps_sampled_lifetime
        while ts < num_timesteps:
            actions, inputs = self._act(self._bulk_obs, explore, lifetime + ts)
            chunk.restart.append(restarting)
            obs, rewards, terminated, truncated, _ = self._try_env_step(self._for_env(actions))
            chunk.obs.append(obs)
            chunk.actions.append(actions)
            chunk.dist_inputs.append(inputs)
            chunk.rewards.append(np.asarray(rewards, dtype=np.float64))
            chunk.terminated.append(np.asarray(terminated, dtype=bool))
            chunk.truncated.append(np.asarray(truncated, dtype=bool))
            chunk.terminated[-1][restarting] = False
            chunk.truncated[-1][restarting] = False
            ts += int(np.sum(~restarting))
            restarting = chunk.terminated[-1] | chunk.truncated[-1]
            self._bulk_obs = obs
        self._restarting = restarting
        return chunk, ts

    @torch.no_grad()
    def _chunk_logp(self, inputs: np.ndarray, actions: np.ndarray, explore: bool) -> np.ndarray:
        """log pi(a | s) of every (step, sub-env) of the chunk, in one call (zeros: greedy)."""
        if not explore:
            return np.zeros(inputs.shape[:2], np.float32)
        rows = inputs.shape[0] * inputs.shape[1]
        logp = log_probs(
            cast(RLModule, self.module).get_exploration_action_dist_cls(),
            torch.from_numpy(inputs.reshape(rows, -1)),
            torch.from_numpy(actions.reshape(rows, *actions.shape[2:])),
        )
        return logp.numpy().reshape(inputs.shape[:2])

    def _episodes(self, chunk: _Chunk, explore: bool) -> tuple[list[SingleAgentEpisode], int]:
        """Cut the chunk's arrays into one episode (chunk) per sub-env segment."""
        obs = {k: np.stack([o[k] for o in chunk.obs]) for k in chunk.obs[0]}
        arrays = {
            "actions": np.stack(chunk.actions),
            "inputs": np.stack(chunk.dist_inputs),
            "rewards": np.stack(chunk.rewards),
            "terminated": np.stack(chunk.terminated),
            "truncated": np.stack(chunk.truncated),
        }
        arrays["logp"] = self._chunk_logp(arrays["inputs"], arrays["actions"], explore)
        restart, ends = np.stack(chunk.restart), arrays["terminated"] | arrays["truncated"]
        steps = len(chunk.actions)
        episodes, done = [], 0
        for i in range(self.num_envs):
            start = 0
            for t in range(steps):
                if restart[t, i]:  # obs t+1 is the first of a new episode
                    start = t + 1
                elif ends[t, i]:
                    episodes.append(self._episode(i, obs, arrays, start, t + 1))
                    done += 1
                    start = t + 1
            if start < steps:  # an ongoing episode: continued by the next sample()
                episodes.append(self._episode(i, obs, arrays, start, steps))
        return episodes, done

    def _episode(
        self, i: int, obs: dict[str, np.ndarray], arrays: dict[str, np.ndarray], a: int, b: int
    ) -> SingleAgentEpisode:
        """Steps ``a..b-1`` of sub-env ``i`` (observations ``a..b``) as an episode chunk."""
        run = self._running[i]
        rewards = arrays["rewards"][a:b, i]
        terminated, truncated = (
            bool(arrays["terminated"][b - 1, i]),
            bool(arrays["truncated"][b - 1, i]),
        )
        episode = SingleAgentEpisode(
            id_=run.episode_id,
            observations=InfiniteLookbackBuffer(
                cast(Any, {k: v[a : b + 1, i] for k, v in obs.items()})  # a finalised Dict
            ),
            observation_space=self._vector_env.single_observation_space,
            infos=[{} for _ in range(b - a + 1)],
            actions=InfiniteLookbackBuffer(arrays["actions"][a:b, i]),
            action_space=self._vector_env.single_action_space,
            rewards=InfiniteLookbackBuffer(rewards),
            terminated=terminated,
            truncated=truncated,
            extra_model_outputs={
                Columns.ACTION_LOGP: InfiniteLookbackBuffer(arrays["logp"][a:b, i]),
                Columns.ACTION_DIST_INPUTS: InfiniteLookbackBuffer(arrays["inputs"][a:b, i]),
                WEIGHTS_SEQ_NO: InfiniteLookbackBuffer(
                    np.full(b - a, self._weights_seq_no, dtype=np.int64)
                ),
            },
            t_started=run.t_started,
            len_lookback_buffer=0,
        )
        run.t_started += b - a
        run.length += b - a
        run.ret += float(rewards.sum())
        if terminated or truncated:
            self._log_episode_metrics(run.length, run.ret, time.perf_counter() - run.start_time)
            self._running[i] = _Running(_new_id())
        return episode


def _new_id() -> str:
    return uuid.uuid4().hex
