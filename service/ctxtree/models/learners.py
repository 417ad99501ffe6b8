"""ctxtree's RLlib learners: RLlib's PPO update, with less Python per minibatch.

Measured on dummy-cartpole (F1, 128-row minibatches), RLlib's ``TorchLearner`` spent about
4 ms per minibatch, of which forward, backward and the optimizer step were less than half.
The rest, and what replaces it here (the arithmetic is unchanged):

- a plain ``torch.optim.Adam`` updates each parameter tensor in its own kernel calls: here
  ``foreach=True`` (a few multi-tensor calls);
- per-tensor clipping (``grad_clip_by="norm"``) took one norm and one comparison per tensor:
  here one ``_foreach_norm`` and one ``_foreach_mul_``;
- ``apply_gradients`` checked every gradient tensor for nan/inf twice, one host sync each:
  here one check over all of them (``torch_skip_nan_gradients`` turns RLlib's off; non-finite
  gradients are still zeroed, as RLlib's default does);
- slicing the ``SampleBatch`` per minibatch: here :class:`IndexedMinibatches`;
- the loss statistics (kept with a window of one, i.e. only the last minibatch's survive the
  reduction) and the off-policyness statistic were computed for every minibatch: here only
  for the last one;
- the steps trained were logged per minibatch (eight metrics each, 4.5% of PPO-Pendulum):
  here once per update, the same sums and the same mean minibatch size (all are equal).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable
from typing import Any, cast

import torch
from ray.rllib.algorithms.algorithm_config import AlgorithmConfig
from ray.rllib.algorithms.ppo.ppo import (
    LEARNER_RESULTS_KL_KEY,
    LEARNER_RESULTS_VF_EXPLAINED_VAR_KEY,
    LEARNER_RESULTS_VF_LOSS_UNCLIPPED_KEY,
    PPOConfig,
)
from ray.rllib.algorithms.ppo.torch.ppo_torch_learner import PPOTorchLearner
from ray.rllib.core.columns import Columns
from ray.rllib.core.learner.learner import ENTROPY_KEY, POLICY_LOSS_KEY, VF_LOSS_KEY, Learner
from ray.rllib.core.learner.torch.torch_learner import TorchLearner
from ray.rllib.core.rl_module.apis import ValueFunctionAPI
from ray.rllib.evaluation.postprocessing import Postprocessing
from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch
from ray.rllib.utils.annotations import override
from ray.rllib.utils.metrics import (
    ALL_MODULES,
    LEARNER_CONNECTOR_SUM_EPISODES_LENGTH_IN,
    LEARNER_CONNECTOR_SUM_EPISODES_LENGTH_OUT,
    NUM_ENV_STEPS_TRAINED,
    NUM_ENV_STEPS_TRAINED_LIFETIME,
    NUM_MODULE_STEPS_TRAINED,
    NUM_MODULE_STEPS_TRAINED_LIFETIME,
)
from ray.rllib.utils.metrics.metrics_logger import MetricsLogger
from ray.rllib.utils.minibatch_utils import MiniBatchCyclicIterator
from ray.rllib.utils.torch_utils import clip_gradients as rllib_clip_gradients
from ray.rllib.utils.torch_utils import explained_variance

from ctxtree.models.array_rollout import ArrayRollout, train_batch
from ctxtree.models.eager_torch import EagerAdam
from ctxtree.models.minibatches import IndexedMinibatches

logger = logging.getLogger(__name__)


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
            optimizer=EagerAdam(params, foreach=True),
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


def zero_non_finite(gradients: Iterable[torch.Tensor | None]) -> bool:
    """Replace nan/inf entries of the gradients in place (RLlib's ``nan_to_num``); any found?

    One norm per tensor in one call and one host sync for all: a tensor's norm is finite
    exactly when its entries are (short of overflow, which is then treated the same way).
    """
    grads = [g for g in gradients if g is not None]
    if not grads:
        return False
    finite = torch.isfinite(torch.stack(torch._foreach_norm(grads)))
    if bool(finite.all()):
        return False
    for grad, ok in zip(grads, finite.tolist(), strict=True):
        if not ok:
            grad.nan_to_num_()
    return True


class LeanUpdateMixin:
    """Per-minibatch bookkeeping of RLlib's update loop cut to what changes the result.

    Needs ``torch_skip_nan_gradients=True`` in the config (set by
    :func:`ctxtree.training.algorithm.build_algorithm_config`): the nan/inf check is here.
    """

    _minibatches: IndexedMinibatches | None = None

    @override(Learner)
    def _create_iterator_if_necessary(self, **kwargs: Any) -> Iterable | None:
        batches = cast(Any, super())._create_iterator_if_necessary(**kwargs)
        self._minibatches = None
        if isinstance(batches, MiniBatchCyclicIterator):
            self._minibatches = IndexedMinibatches.replacing(batches)
        return self._minibatches or batches

    def records_minibatch_metrics(self) -> bool:
        """Whether this minibatch's window-of-one statistics survive (the last one's do)."""
        return self._minibatches is None or self._minibatches.on_last

    @override(Learner)
    def _log_steps_trained_metrics(self, batch: MultiAgentBatch) -> None:
        """With the last minibatch, RLlib's steps-trained metrics of it, and the earlier
        minibatches' rows added to the sums."""
        minibatches = self._minibatches
        if minibatches is None or minibatches.on_last:
            cast(Any, super())._log_steps_trained_metrics(batch)
        if minibatches is not None and minibatches.on_last and minibatches.earlier_rows:
            _log_rows_trained(
                cast(Learner, self).metrics,
                modules=list(batch.policy_batches),
                rows=minibatches.earlier_rows,
            )

    @override(TorchLearner)
    def _compute_off_policyness(self, batch: dict[str, Any]) -> None:
        if self.records_minibatch_metrics():
            cast(Any, super())._compute_off_policyness(batch)

    @staticmethod
    @override(TorchLearner)
    def _get_clip_function() -> Callable:
        return clip_gradients

    @override(Learner)
    def postprocess_gradients(self, gradients_dict: dict[Any, Any]) -> dict[Any, Any]:
        gradients = cast(Any, super()).postprocess_gradients(gradients_dict)
        if zero_non_finite(gradients.values()):
            logger.warning("Gradients contain nan/inf values: set to zero (RLlib's default).")
        return cast(dict[Any, Any], gradients)


def _log_rows_trained(metrics: MetricsLogger, *, modules: list[str], rows: int) -> None:
    """``rows`` more steps trained by each of ``modules``, in the sums RLlib's learner logs."""
    every = [(NUM_MODULE_STEPS_TRAINED, "sum"), (NUM_MODULE_STEPS_TRAINED_LIFETIME, "lifetime_sum")]
    for module in modules:
        for name, reduce in every:
            # as RLlib's: all but the per-module sum with throughput
            throughput = reduce != "sum"
            metrics.log_value((module, name), rows, reduce=reduce, with_throughput=throughput)
            metrics.log_value((ALL_MODULES, name), rows, reduce=reduce, with_throughput=True)
    for name, reduce in [
        (NUM_ENV_STEPS_TRAINED, "sum"),
        (NUM_ENV_STEPS_TRAINED_LIFETIME, "lifetime_sum"),
    ]:
        metrics.log_value((ALL_MODULES, name), rows, reduce=reduce, with_throughput=True)


class ArrayBatchMixin:
    """Builds the train batch from :class:`ArrayRollout` samples without episodes, exactly
    as RLlib's PPO learner connector would from their episodes
    (:mod:`ctxtree.models.array_rollout`); episodes still go through the connector."""

    takes_array_rollouts = True

    @override(Learner)
    def _make_batch_if_necessary(self, training_data: Any) -> Any:
        rollouts = training_data.episodes
        if not rollouts or not all(isinstance(r, ArrayRollout) for r in rollouts):
            return cast(Any, super())._make_batch_if_necessary(training_data)
        learner = cast(TorchLearner, self)
        (module_id,) = learner.module.keys()
        config = cast(PPOConfig, learner.config.get_config_for_module(module_id))
        columns = train_batch(
            rollouts,
            module=learner.module[module_id].unwrapped(),
            gamma=config.gamma,
            lambda_=config.lambda_,
        )
        rows = len(columns[Columns.LOSS_MASK])
        # the two sizes RLlib's learner connector logs: episode steps in, rows out
        learner.metrics.log_value(
            (ALL_MODULES, LEARNER_CONNECTOR_SUM_EPISODES_LENGTH_IN), sum(map(len, rollouts))
        )
        learner.metrics.log_value((ALL_MODULES, LEARNER_CONNECTOR_SUM_EPISODES_LENGTH_OUT), rows)
        return MultiAgentBatch({module_id: SampleBatch(columns)}, env_steps=rows)


class PPOLearner(ForeachAdamMixin, LeanUpdateMixin, ArrayBatchMixin, PPOTorchLearner):
    """RLlib's PPO learner: the same update, less overhead (module docstring)."""

    @override(PPOTorchLearner)
    def compute_loss_for_module(
        self, *, module_id: str, config: AlgorithmConfig, batch: dict[str, Any], fwd_out: dict
    ) -> torch.Tensor:
        """RLlib's PPO loss (clipped surrogate, squared value error, entropy bonus).

        The terms of ``PPOTorchLearner.compute_loss_for_module`` without the KL term (ctxtree
        never uses it; with it RLlib's own loss runs); the loss mask (the learner connector's
        bootstrap rows) is a weighted mean rather than boolean indexing, which syncs per
        mean; the statistics are computed for the last minibatch only.
        """
        config = cast(PPOConfig, config)
        if config.use_kl_loss:
            return cast(
                torch.Tensor,
                super().compute_loss_for_module(
                    module_id=module_id, config=config, batch=batch, fwd_out=fwd_out
                ),
            )
        mean = _masked_mean(batch.get(Columns.LOSS_MASK))
        module = self.module[module_id].unwrapped()
        dist = module.get_train_action_dist_cls()
        curr = dist.from_logits(fwd_out[Columns.ACTION_DIST_INPUTS])
        logp = cast(torch.Tensor, curr.logp(batch[Columns.ACTIONS]))
        surrogate = _clipped_surrogate(logp, batch, config.clip_param)
        values = cast(ValueFunctionAPI, module).compute_values(
            batch, embeddings=fwd_out.get(Columns.EMBEDDINGS)
        )
        targets = batch[Postprocessing.VALUE_TARGETS]
        vf_loss = torch.pow(values - targets, 2.0)
        vf_loss_clipped = torch.clamp(vf_loss, 0, config.vf_clip_param)
        per_row = -surrogate + config.vf_loss_coeff * vf_loss_clipped
        coeff = self.entropy_coeff_schedulers_per_module[module_id].get_current_value()
        record = self.records_minibatch_metrics()
        entropy = curr.entropy() if coeff or record else None
        if coeff:
            per_row = per_row - coeff * cast(torch.Tensor, entropy)
        if record:
            self.metrics.log_dict(
                {
                    POLICY_LOSS_KEY: -mean(surrogate),
                    VF_LOSS_KEY: mean(vf_loss_clipped),
                    LEARNER_RESULTS_VF_LOSS_UNCLIPPED_KEY: mean(vf_loss),
                    LEARNER_RESULTS_VF_EXPLAINED_VAR_KEY: explained_variance(targets, values),
                    ENTROPY_KEY: mean(cast(torch.Tensor, entropy)),
                    LEARNER_RESULTS_KL_KEY: torch.tensor(0.0),
                },
                key=module_id,
                window=1,
            )
        return mean(per_row)


def _clipped_surrogate(logp: torch.Tensor, batch: dict[str, Any], clip: float) -> torch.Tensor:
    """PPO's clipped surrogate objective, per row: the probability ratio of the actions
    against the sampling policy's, times the advantages, clipped to 1 +- ``clip``."""
    ratio = torch.exp(logp - batch[Columns.ACTION_LOGP])
    advantages = batch[Postprocessing.ADVANTAGES]
    return torch.min(advantages * ratio, advantages * torch.clamp(ratio, 1 - clip, 1 + clip))


def _masked_mean(mask: torch.Tensor | None) -> Callable[[torch.Tensor], torch.Tensor]:
    """The mean over the rows ``mask`` keeps (all rows without a mask), without a sync."""
    if mask is None:
        return torch.mean
    kept = mask.sum()
    return lambda x: torch.where(mask, x, torch.zeros_like(x)).sum() / kept
