"""PPO and A2C whose env runner and learner share one process: no per-update weight copies.

With no remote env runners and no remote learners (ctxtree's default on a small machine),
RLlib still copies the module's weights after every update: the learner's state dict to
numpy, into Ray's object store, and back into the runner's own (inference-only) copy. On
A2C-Acrobot that was 10% of training (py-spy and cProfile, 256-step updates). Here the local
runner acts with the learner's module itself, so there is nothing to copy; the actions, their
log-probabilities and every update are the same as with the copies (the copy was exact), which
tests/test_in_process.py checks weight for weight. Every result also carried the config as a
dict, deep-copied each iteration (6% of A2C-Acrobot): the config is frozen once built, so it is
converted once. And RLlib reduces the runner's and the learner's metrics after every update
(four times per 1000-step iteration of A2C's 256-step batches, 15-19% of A2C-Acrobot): here
the updates of one iteration run in one training step and their metrics are reduced once. The
training is the same; an iteration's training return is then the mean over its episodes (the
runner's window of 100), where RLlib's per-update reductions averaged the per-update means.

APPO is left alone: its learner updates the module in a background thread while the runner
samples, so a shared module would change under the runner.
"""

from __future__ import annotations

import time
from typing import Any, cast

from ray.rllib.algorithms.algorithm import Algorithm
from ray.rllib.algorithms.algorithm_config import AlgorithmConfig
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.core import DEFAULT_MODULE_ID
from ray.rllib.core.learner.learner import Learner
from ray.rllib.core.learner.learner_group import LearnerGroup
from ray.rllib.env.env_runner import EnvRunner
from ray.rllib.env.env_runner_group import EnvRunnerGroup
from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner
from ray.rllib.utils.annotations import override
from ray.rllib.utils.metrics import (
    ENV_RUNNER_RESULTS,
    ENV_RUNNER_SAMPLING_TIMER,
    LEARNER_RESULTS,
    LEARNER_UPDATE_TIMER,
    NUM_ENV_STEPS_SAMPLED_LIFETIME,
    TIMERS,
)
from ray.rllib.utils.metrics.metrics_logger import MetricsLogger
from ray.tune import Trainable


def shares_learner_module(config: AlgorithmConfig) -> bool:
    """Whether the runner that samples and the learner that updates live in this process."""
    return (
        config.num_env_runners == 0 and config.num_learners == 0 and config.create_local_env_runner
    )


class LearnerModuleRunners(EnvRunnerGroup):
    """An env runner group whose local runner acts with the learner's own module.

    RLlib builds its group inside ``Algorithm.setup`` with no hook for the class, so
    :class:`InProcessAlgorithm` gives the built group this class; it adds no state.
    """

    @override(EnvRunnerGroup)
    def sync_weights(
        self,
        policies: list[str] | None = None,
        from_worker_or_learner_group: EnvRunner | LearnerGroup | None = None,
        to_worker_indices: list[int] | None = None,
        global_vars: dict[str, Any] | None = None,
        timeout_seconds: float | None = 0.0,
        inference_only: bool | None = False,
    ) -> None:
        """Nothing to copy from the learner group (its module is the runner's), only from
        elsewhere (another runner) or with global vars."""
        shared = isinstance(from_worker_or_learner_group, LearnerGroup)
        if shared and global_vars is None and not self.num_remote_workers():
            return
        super().sync_weights(
            policies=policies,
            from_worker_or_learner_group=from_worker_or_learner_group,
            to_worker_indices=to_worker_indices,
            global_vars=global_vars,
            timeout_seconds=timeout_seconds,
            inference_only=inference_only,
        )


class InProcessAlgorithm(Algorithm):
    """Algorithm mixin: the local runner shares the local learner's module (see module doc)."""

    _config_dict: dict[str, Any] | None = None
    _in_process: tuple[SingleAgentEnvRunner, Learner] | None = None
    """The local runner and learner when they share the module, else None."""

    @override(Algorithm)
    def setup(self, config: Any) -> None:
        super().setup(config)
        runners = self.env_runner_group
        local = runners.local_env_runner if runners is not None else None
        if self.learner_group is None or local is None:
            return
        if not shares_learner_module(cast(AlgorithmConfig, self.config)):
            return
        learners = self.learner_group.foreach_learner(lambda learner: learner)
        learner = cast(Learner, next(r.get() for r in learners))
        runner = cast(SingleAgentEnvRunner, local)
        runner.module = learner.module[DEFAULT_MODULE_ID]
        cast(EnvRunnerGroup, runners).__class__ = LearnerModuleRunners
        self._in_process = (runner, learner)

    @override(Algorithm)
    def training_step(self) -> None:
        """All of an iteration's updates (sample a train batch, update on it, until the
        iteration's env steps), the runner's and learner's metrics reduced once at the end.

        The same samples and updates as RLlib's training step called until the iteration
        ends; the learners read only the lifetime env steps (schedules). RLlib's step is
        kept where the deferred metrics would be read between updates (the KL coefficient's
        adaptation) or the iteration counts trained steps.
        """
        config = cast(PPOConfig, self.config)
        deferred = not (config.use_kl_loss or config.min_train_timesteps_per_iteration)
        if self._in_process is None or not deferred:
            super().training_step()
            return
        runner, learner = self._in_process
        metrics = cast(MetricsLogger, self.metrics)
        self._update_until_iteration_ends(config, runner=runner, learner=learner)
        metrics.aggregate([runner.get_metrics()], key=ENV_RUNNER_RESULTS)
        metrics.aggregate([learner.metrics.reduce()], key=LEARNER_RESULTS)

    def _update_until_iteration_ends(
        self, config: PPOConfig, *, runner: SingleAgentEnvRunner, learner: Learner
    ) -> None:
        """Sample a train batch and update on it (metrics not reduced), until the
        iteration's env steps and seconds, as RLlib's iteration loop counts them."""
        metrics = cast(MetricsLogger, self.metrics)
        lifetime = metrics.peek((ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME), default=0)
        start, sampled = time.perf_counter(), 0
        while True:
            with metrics.log_time((TIMERS, ENV_RUNNER_SAMPLING_TIMER)):
                episodes = _sample_batch(runner, env_steps=config.total_train_batch_size)
            sampled += sum(episode.env_steps() for episode in episodes)
            with metrics.log_time((TIMERS, LEARNER_UPDATE_TIMER)):
                learner.update(
                    episodes=episodes,
                    timesteps={NUM_ENV_STEPS_SAMPLED_LIFETIME: lifetime + sampled},
                    num_epochs=config.num_epochs,
                    minibatch_size=config.minibatch_size,
                    shuffle_batch_per_epoch=config.shuffle_batch_per_epoch,
                    _no_metrics_reduce=True,
                )
            if sampled >= (config.min_sample_timesteps_per_iteration or 0) and (
                time.perf_counter() - start >= (config.min_time_s_per_iteration or 0)
            ):
                return

    @override(Algorithm)
    def get_auto_filled_metrics(
        self,
        now: Any = None,
        time_this_iter: float | None = None,
        timestamp: int | None = None,
        debug_metrics_only: bool = False,
    ) -> dict:
        """Tune's per-result fields, the config as a dict converted once (it is frozen)."""
        auto = Trainable.get_auto_filled_metrics(
            self, now, time_this_iter, timestamp, debug_metrics_only
        )
        if self._config_dict is None:
            self._config_dict = cast(AlgorithmConfig, self.config).to_dict()
        auto["config"] = dict(self._config_dict)
        return auto


def _sample_batch(runner: SingleAgentEnvRunner, *, env_steps: int) -> list[Any]:
    """``sample()`` calls until ``env_steps`` env steps, as RLlib's synchronous sampling of
    one local runner makes them (episodes, or ctxtree's array rollouts)."""
    episodes: list[Any] = []
    while sum(episode.env_steps() for episode in episodes) < env_steps:
        episodes.extend(runner.sample())
    return episodes
