"""ctxtree's RLlib learners: RLlib's own losses, with multi-tensor optimizer steps.

RLlib's ``TorchLearner`` builds a plain ``torch.optim.Adam``, which on the CPU updates each
parameter tensor in its own small kernel calls; ``foreach=True`` updates them all in a few
multi-tensor calls. Per-tensor gradient clipping (``grad_clip_by="norm"``) likewise takes one
norm per tensor and a Python comparison each; here all norms come from one ``_foreach_norm``
and the scaling from one ``_foreach_mul_``. The arithmetic is Adam's and RLlib's clip's.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, cast

import torch
from ray.rllib.algorithms.algorithm_config import AlgorithmConfig
from ray.rllib.algorithms.ppo.torch.ppo_torch_learner import PPOTorchLearner
from ray.rllib.core.learner.torch.torch_learner import TorchLearner
from ray.rllib.utils.annotations import override
from ray.rllib.utils.torch_utils import clip_gradients as rllib_clip_gradients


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


def clip_gradients(
    gradients_dict: dict[Any, torch.Tensor | None], *, grad_clip: float, grad_clip_by: str
) -> torch.Tensor | None:
    """RLlib's ``clip_gradients``, with the per-tensor ("norm") case in foreach calls."""
    if grad_clip_by != "norm":
        return cast(
            torch.Tensor | None,
            rllib_clip_gradients(gradients_dict, grad_clip=grad_clip, grad_clip_by=grad_clip_by),
        )
    grads = [g for g in gradients_dict.values() if g is not None]
    if grads:
        norms = torch.stack(torch._foreach_norm(grads)).nan_to_num(neginf=-10e8, posinf=10e8)
        scale = torch.where(norms > grad_clip, grad_clip / norms, torch.ones_like(norms))
        torch._foreach_mul_(grads, scale.tolist())
    return None


class ForeachClipMixin:
    """Gradient clipping through :func:`clip_gradients`."""

    @staticmethod
    @override(TorchLearner)
    def _get_clip_function() -> Callable:
        return clip_gradients


class PPOLearner(ForeachAdamMixin, ForeachClipMixin, PPOTorchLearner):
    """RLlib's PPO learner with the foreach Adam."""
