"""RLlib's PPO, with the env runner using the learner's module when both are local."""

from __future__ import annotations

from ray.rllib.algorithms.ppo import PPO as RLlibPPO
from ray.rllib.algorithms.ppo import PPOConfig as RLlibPPOConfig
from ray.rllib.utils.annotations import override

from ctxtree.models.in_process import InProcessAlgorithm


class PPOConfig(RLlibPPOConfig):
    """RLlib's PPOConfig, building ctxtree's :class:`PPO`."""

    def __init__(self, algo_class: type | None = None) -> None:
        super().__init__(algo_class=algo_class or PPO)


class PPO(InProcessAlgorithm, RLlibPPO):
    """RLlib's PPO update and training step (:mod:`ctxtree.models.in_process`)."""

    @classmethod
    @override(RLlibPPO)
    def get_default_config(cls) -> PPOConfig:
        return PPOConfig()
