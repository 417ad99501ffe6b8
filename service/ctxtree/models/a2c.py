"""A2C on RLlib's new API stack (RLlib itself no longer ships it).

Synchronous advantage actor-critic: each iteration samples ``train_batch_size`` env steps from
all env runners synchronously, computes GAE advantages and value targets (the same learner
connector PPO uses, which standardises the advantages per batch; with
``standardize_advantages`` off the loss uses them as computed, V_target - V(s, c), as
Stable-Baselines3's A2C does), and takes exactly one gradient step on the whole batch with
the loss

    -log pi(a|s, c) * A  +  vf_loss_coeff * (V(s, c) - V_target)^2  -  entropy_coeff * H(pi)

No probability ratio, no clipping, no KL term, no minibatches or epochs. The algorithm reuses
PPO's synchronous ``training_step`` with ``num_epochs=1`` and ``minibatch_size=None`` (the
whole batch in one step), so only the loss differs; :class:`A2CConfig` refuses settings that
would turn it back into something else.
"""

from __future__ import annotations

from typing import Any, cast

import torch
from ray.rllib.algorithms.algorithm_config import AlgorithmConfig
from ray.rllib.algorithms.ppo.torch.ppo_torch_learner import PPOTorchLearner
from ray.rllib.core.columns import Columns
from ray.rllib.core.learner.learner import ENTROPY_KEY, POLICY_LOSS_KEY, VF_LOSS_KEY
from ray.rllib.core.rl_module.apis import ValueFunctionAPI
from ray.rllib.core.rl_module.rl_module import RLModule
from ray.rllib.evaluation.postprocessing import Postprocessing
from ray.rllib.utils.annotations import override
from ray.rllib.utils.torch_utils import explained_variance

from ctxtree.models.learners import PPOLearner
from ctxtree.models.ppo import PPO, PPOConfig


class A2CConfig(PPOConfig):
    """Config of :class:`A2C`: PPOConfig's fields, A2C's defaults and constraints."""

    def __init__(self, algo_class: type | None = None) -> None:
        """What makes it A2C; hyperparameters come from ctxtree's defaults table
        (:mod:`ctxtree.config.defaults`) like every other algorithm's."""
        super().__init__(algo_class=algo_class or A2C)
        self.num_epochs = 1
        self.minibatch_size = None
        self.use_kl_loss = False
        self.kl_coeff = 0.0
        self.standardize_advantages = True
        """False: the loss's advantages are V_target - V(s, c), not standardised."""

    @override(PPOConfig)
    def get_default_learner_class(self) -> type:
        return A2CTorchLearner

    @override(PPOConfig)
    def validate(self) -> None:
        super().validate()
        if self.num_epochs != 1:
            raise ValueError(f"A2C takes one gradient step per batch: num_epochs={self.num_epochs}")
        if self.minibatch_size not in (None, self.train_batch_size):
            raise ValueError(
                f"A2C updates on the whole batch: minibatch_size={self.minibatch_size} must be "
                f"None or equal to train_batch_size={self.train_batch_size}"
            )
        if self.use_kl_loss:
            raise ValueError("A2C has no KL term: use_kl_loss must be False")


class A2CTorchLearner(PPOLearner):
    """Learner with the A2C loss (GAE from PPOLearner's connector, no ratio or clipping)."""

    @override(PPOTorchLearner)
    def compute_loss_for_module(
        self, *, module_id: str, config: AlgorithmConfig, batch: dict[str, Any], fwd_out: dict
    ) -> torch.Tensor:
        module = cast(ValueFunctionAPI, self.module[module_id].unwrapped())
        mask = batch.get(Columns.LOSS_MASK)

        def mean(x: torch.Tensor) -> torch.Tensor:
            return torch.mean(x) if mask is None else torch.sum(x[mask]) / torch.sum(mask)

        dist_cls = cast(RLModule, module).get_train_action_dist_cls()
        dist = dist_cls.from_logits(fwd_out[Columns.ACTION_DIST_INPUTS])
        logp = cast(torch.Tensor, dist.logp(batch[Columns.ACTIONS]))
        values = module.compute_values(batch, embeddings=fwd_out.get(Columns.EMBEDDINGS))
        targets = batch[Postprocessing.VALUE_TARGETS]
        advantages = batch[Postprocessing.ADVANTAGES]
        if not cast(A2CConfig, config).standardize_advantages:
            # one step per batch: V is the network GAE read, so this is GAE's own advantage
            advantages = (targets - values).detach()
        policy_loss = mean(-logp * advantages)
        vf_loss = mean(torch.pow(values - targets, 2.0))
        entropy = mean(cast(torch.Tensor, dist.entropy()))
        coeff = self.entropy_coeff_schedulers_per_module[module_id].get_current_value()
        total = policy_loss + cast(A2CConfig, config).vf_loss_coeff * vf_loss - coeff * entropy
        self.metrics.log_dict(
            {
                POLICY_LOSS_KEY: policy_loss,
                VF_LOSS_KEY: vf_loss,
                ENTROPY_KEY: entropy,
                "vf_explained_var": explained_variance(targets, values),
            },
            key=module_id,
            window=1,
        )
        return total


class A2C(PPO):
    """Synchronous advantage actor-critic (see module docstring)."""

    @classmethod
    @override(PPO)
    def get_default_config(cls) -> A2CConfig:
        return A2CConfig()
