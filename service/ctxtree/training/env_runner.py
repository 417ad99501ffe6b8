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
in arrays, cut once per ``sample()`` into episode segments. A learner that builds its batch
from arrays (``takes_array_rollouts``: ctxtree's PPO and A2C learners, one learner) gets
them as one :class:`~ctxtree.models.array_rollout.ArrayRollout`; any other (APPO's, or
several learners, whose samples RLlib shards by slicing episodes) gets
``SingleAgentEpisode`` chunks.

It applies to jobs without custom connectors (ctxtree's own) and to vector envs with
next-step autoreset (every ctxtree env). Sampling whole episodes (``evaluate()``) and random
actions go through RLlib's own loop.
"""

from __future__ import annotations

import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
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

from ctxtree.models.array_rollout import ArrayRollout, Segment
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
        with _eval_mode(cast(torch.nn.Module, self.module)):
            chunk, ts = self._bulk_steps(num_timesteps, explore)
            obs, arrays = self._arrays(chunk, explore)
        segments = _segments(arrays)
        as_arrays = self._array_rollouts
        rollout: list[Any] = [self._rollout(obs, arrays, segments, ts)] if as_arrays else []
        done = 0
        for seg in segments:  # an episode chunk takes its sub-env's state before advancing it
            if not as_arrays:
                rollout.append(self._episode(obs, arrays, seg))
            done += self._advance(seg, arrays)
        self._log_env_steps(metric=self._metrics_num_env_steps_sampled, num_steps=ts)
        self._increase_sampled_metrics(ts, done)
        return cast(list[SingleAgentEpisode], rollout)  # an ArrayRollout stands in for them

    @property
    def _array_rollouts(self) -> bool:
        """Whether the learner takes :class:`ArrayRollout` (its class says so), and there is
        one: RLlib shards the samples of several learners by slicing episodes."""
        takes = getattr(self.config.learner_class, "takes_array_rollouts", False)
        return bool(takes) and self.config.num_learners <= 1

    def _rollout(
        self,
        obs: dict[str, np.ndarray],
        arrays: dict[str, np.ndarray],
        segments: list[Segment],
        ts: int,
    ) -> ArrayRollout:
        return ArrayRollout(
            obs=obs,
            actions=arrays["actions"],
            logp=arrays["logp"],
            dist_inputs=arrays["inputs"],
            rewards=arrays["rewards"],
            weights_seq_no=int(self._weights_seq_no),
            segments=tuple(segments),
            steps=ts,
        )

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

    def _arrays(
        self, chunk: _Chunk, explore: bool
    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """The chunk's observations (step + 1, sub-env) and other columns (step, sub-env)."""
        obs = {k: np.stack([o[k] for o in chunk.obs]) for k in chunk.obs[0]}
        arrays = {
            "actions": np.stack(chunk.actions),
            "inputs": np.stack(chunk.dist_inputs),
            "rewards": np.stack(chunk.rewards),
            "terminated": np.stack(chunk.terminated),
            "truncated": np.stack(chunk.truncated),
            "restart": np.stack(chunk.restart),
        }
        arrays["logp"] = self._chunk_logp(arrays["inputs"], arrays["actions"], explore)
        return obs, arrays

    def _episode(
        self, obs: dict[str, np.ndarray], arrays: dict[str, np.ndarray], seg: Segment
    ) -> SingleAgentEpisode:
        """Segment ``seg`` as an episode chunk."""
        run, i, a, b = self._running[seg.env], seg.env, seg.start, seg.end
        return SingleAgentEpisode(
            id_=run.episode_id,
            observations=InfiniteLookbackBuffer(
                cast(Any, {k: v[a : b + 1, i] for k, v in obs.items()})  # a finalised Dict
            ),
            observation_space=self._vector_env.single_observation_space,
            infos=[{} for _ in range(b - a + 1)],
            actions=InfiniteLookbackBuffer(arrays["actions"][a:b, i]),
            action_space=self._vector_env.single_action_space,
            rewards=InfiniteLookbackBuffer(arrays["rewards"][a:b, i]),
            terminated=seg.terminated,
            truncated=seg.truncated,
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

    def _advance(self, seg: Segment, arrays: dict[str, np.ndarray]) -> bool:
        """Carry the segment's sub-env episode forward; log it if it ended (True then)."""
        run = self._running[seg.env]
        run.t_started += seg.end - seg.start
        run.length += seg.end - seg.start
        run.ret += float(arrays["rewards"][seg.start : seg.end, seg.env].sum())
        if seg.terminated or seg.truncated:
            self._log_episode_metrics(run.length, run.ret, time.perf_counter() - run.start_time)
            self._running[seg.env] = _Running(_new_id())
            return True
        return False


@contextmanager
def _eval_mode(module: torch.nn.Module) -> Iterator[None]:
    """Eval mode for a chunk, then the module's mode before it.

    In eval mode, RLlib's per-step forward_exploration (eval, forward, restore the mode)
    switches nothing (ContextualModule.train skips a switch to the current mode). The mode
    comes back because the module may be the learner's (:mod:`ctxtree.models.in_process`),
    whose training-mode forwards track F1's state moment.
    """
    training = module.training
    module.eval()
    try:
        yield
    finally:
        module.train(training)


def _segments(arrays: dict[str, np.ndarray]) -> list[Segment]:
    """The chunk's episode segments, sub-env by sub-env, each in time order."""
    restart, ends = arrays["restart"], arrays["terminated"] | arrays["truncated"]
    steps, envs = restart.shape
    segments = []
    for i in range(envs):
        start = 0
        for t in range(steps):
            if restart[t, i]:  # obs t+1 is the first of a new episode
                start = t + 1
            elif ends[t, i]:
                segments.append(_segment(arrays, i, start, t + 1))
                start = t + 1
        if start < steps:  # an ongoing episode: continued by the next sample()
            segments.append(_segment(arrays, i, start, steps))
    return segments


def _segment(arrays: dict[str, np.ndarray], i: int, a: int, b: int) -> Segment:
    return Segment(
        env=i,
        start=a,
        end=b,
        terminated=bool(arrays["terminated"][b - 1, i]),
        truncated=bool(arrays["truncated"][b - 1, i]),
    )


def _new_id() -> str:
    return uuid.uuid4().hex
