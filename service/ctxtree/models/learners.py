"""ctxtree's RLlib learners: RLlib's own losses, with a multi-tensor Adam step.

RLlib's ``TorchLearner`` builds a plain ``torch.optim.Adam``, which on the CPU updates each
parameter tensor in its own small kernel calls; ``foreach=True`` updates them all in a few
multi-tensor calls. The arithmetic is Adam's either way.
"""

from __future__ import annotations

from typing import cast

import torch
from ray.rllib.algorithms.algorithm_config import AlgorithmConfig
from ray.rllib.algorithms.ppo.torch.ppo_torch_learner import PPOTorchLearner
from ray.rllib.core.learner.torch.torch_learner import TorchLearner
from ray.rllib.utils.annotations import override


class ForeachAdamMixin:
    """``configure_optimizers_for_module`` with a multi-tensor (foreach) Adam."""

    @override(TorchLearner)
    def configure_optimizers_for_module(
        self, module_id: str, config: AlgorithmConfig | None = None
    ) -> None:
        learner = cast(TorchLearner, self)
        params = learner.get_parameters(learner.module[module_id])
        learner.register_optimizer(
            module_id=module_id,
            optimizer=torch.optim.Adam(params, foreach=True),
            params=params,
            lr_or_lr_schedule=config.lr if config is not None else learner.config.lr,
        )


class PPOLearner(ForeachAdamMixin, PPOTorchLearner):
    """RLlib's PPO learner with the foreach Adam."""
