"""PPO and A2C whose env runner and learner share one process: no per-update weight copies.

With no remote env runners and no remote learners (ctxtree's default on a small machine),
RLlib still copies the module's weights after every update: the learner's state dict to
numpy, into Ray's object store, and back into the runner's own (inference-only) copy. On
A2C-Acrobot that was 10% of training (py-spy and cProfile, 256-step updates). Here the local
runner acts with the learner's module itself, so there is nothing to copy; the actions, their
log-probabilities and every update are the same as with the copies (the copy was exact), which
tests/test_in_process.py checks weight for weight. Every result also carried the config as a
dict, deep-copied each iteration (6% of A2C-Acrobot): the config is frozen once built, so it is
converted once.

APPO is left alone: its learner updates the module in a background thread while the runner
samples, so a shared module would change under the runner.
"""

from __future__ import annotations

from typing import Any, cast

from ray.rllib.algorithms.algorithm import Algorithm
from ray.rllib.algorithms.algorithm_config import AlgorithmConfig
from ray.rllib.core import DEFAULT_MODULE_ID
from ray.rllib.core.learner.learner_group import LearnerGroup
from ray.rllib.env.env_runner import EnvRunner
from ray.rllib.env.env_runner_group import EnvRunnerGroup
from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner
from ray.rllib.utils.annotations import override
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

    @override(Algorithm)
    def setup(self, config: Any) -> None:
        super().setup(config)
        runners = self.env_runner_group
        local = runners.local_env_runner if runners is not None else None
        if self.learner_group is None or local is None:
            return
        if not shares_learner_module(cast(AlgorithmConfig, self.config)):
            return
        learners = self.learner_group.foreach_learner(lambda learner: learner.module)
        cast(SingleAgentEnvRunner, local).module = next(r.get() for r in learners)[
            DEFAULT_MODULE_ID
        ]
        cast(EnvRunnerGroup, runners).__class__ = LearnerModuleRunners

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
