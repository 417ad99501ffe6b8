"""ctxtree's PPO learner: RLlib's loss, gradients and minibatch plan with less overhead."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from ray.rllib.algorithms.ppo.torch.ppo_torch_learner import PPOTorchLearner
from ray.rllib.core import DEFAULT_MODULE_ID
from ray.rllib.core.columns import Columns
from ray.rllib.core.learner.learner import Learner
from ray.rllib.evaluation.postprocessing import Postprocessing
from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch
from ray.rllib.utils.metrics import ALL_MODULES
from ray.rllib.utils.minibatch_utils import MiniBatchCyclicIterator
from ray.rllib.utils.torch_utils import clip_gradients as rllib_clip_gradients

from ctxtree.envs import CONTEXT, OBS, env_config, make_env
from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import load_job
from ctxtree.models.learners import PPOLearner, clip_gradients, zero_non_finite
from ctxtree.models.minibatches import IndexedMinibatches
from ctxtree.training.algorithm import build_algorithm_config

from conftest import JOBS


def _learner_and_batch(family: str, *, entropy_coeff: float, masked: bool, rows: int = 64):
    """A built ctxtree PPO learner of ``dummy-<family>`` and a random train batch for it."""
    job = load_job(JOBS / f"dummy-{family}.yaml")
    contexts = sample_contexts(job.contexts)
    config = build_algorithm_config(job=job, contexts=contexts, algorithm="ppo")
    config.training(entropy_coeff=entropy_coeff, vf_clip_param=2.0)
    env = make_env(env_config(family=family, contexts=contexts))
    learner = config.build_learner(env=env)
    assert isinstance(learner, PPOLearner)
    module = learner.module[DEFAULT_MODULE_ID].unwrapped()
    rng = np.random.default_rng(0)
    obs = [env.reset(seed=i)[0] for i in range(rows)]
    actions = np.stack([env.action_space.sample() for _ in range(rows)])
    batch = {
        Columns.OBS: {
            OBS: torch.as_tensor(np.stack([o[OBS] for o in obs])),
            CONTEXT: torch.as_tensor(np.stack([o[CONTEXT] for o in obs])),
        },
        Columns.ACTIONS: torch.as_tensor(actions),
        Postprocessing.ADVANTAGES: torch.as_tensor(rng.normal(size=rows), dtype=torch.float32),
        Postprocessing.VALUE_TARGETS: torch.as_tensor(
            rng.normal(scale=3.0, size=rows), dtype=torch.float32
        ),
    }
    with torch.no_grad():
        logits = module.forward_train(batch)[Columns.ACTION_DIST_INPUTS]
        dist = module.get_train_action_dist_cls().from_logits(logits)
        batch[Columns.ACTION_DIST_INPUTS] = logits  # read by RLlib's loss only (for its KL)
        # the sampling policy: the current one, perturbed, so that ratios leave the clip range
        batch[Columns.ACTION_LOGP] = dist.logp(batch[Columns.ACTIONS]) + torch.as_tensor(
            rng.normal(scale=0.5, size=rows), dtype=torch.float32
        )
    if masked:  # the learner connector's bootstrap rows are masked out of the loss
        batch[Columns.LOSS_MASK] = torch.as_tensor(rng.random(rows) > 0.2)
    return learner, config, module, batch


def _loss_and_grads(loss_fn, learner, config, module, batch):
    module.zero_grad(set_to_none=True)
    fwd = module.forward_train(batch)
    loss = loss_fn(learner, module_id=DEFAULT_MODULE_ID, config=config, batch=batch, fwd_out=fwd)
    loss.backward()
    return loss.detach(), {n: p.grad.clone() for n, p in module.named_parameters()}


@pytest.mark.parametrize(
    ("family", "entropy_coeff", "masked"),
    [("cartpole", 0.0, True), ("cartpole", 0.0, False), ("pendulum", 0.01, True)],
)
def test_ppo_loss_and_gradients_are_rllibs(ray_local, family, entropy_coeff, masked):
    learner, config, module, batch = _learner_and_batch(
        family, entropy_coeff=entropy_coeff, masked=masked
    )
    ours, our_grads = _loss_and_grads(
        PPOLearner.compute_loss_for_module, learner, config, module, batch
    )
    theirs, their_grads = _loss_and_grads(
        PPOTorchLearner.compute_loss_for_module, learner, config, module, batch
    )
    torch.testing.assert_close(ours, theirs)
    assert our_grads.keys() == their_grads.keys()
    for name, grad in our_grads.items():
        torch.testing.assert_close(grad, their_grads[name], msg=name)
    assert any(g.abs().sum() > 0 for g in our_grads.values())


def _batch(rows: int) -> MultiAgentBatch:
    column = torch.arange(rows)
    nested = {OBS: column.float()[:, None].repeat(1, 3), CONTEXT: -column.float()}
    data = {"row": column, Columns.OBS: nested, "np": np.arange(rows)}
    return MultiAgentBatch({DEFAULT_MODULE_ID: SampleBatch(data)}, env_steps=rows)


@pytest.mark.parametrize(("rows", "size", "epochs"), [(2000, 128, 10), (1030, 64, 6), (50, 64, 2)])
def test_indexed_minibatches_follow_rllibs_plan(rows, size, epochs):
    torch.manual_seed(0)
    cyclic = MiniBatchCyclicIterator(
        _batch(rows), num_epochs=epochs, minibatch_size=size, shuffle_batch_per_epoch=True
    )
    ours = IndexedMinibatches.replacing(cyclic)
    assert ours is not None
    got = list(ours)
    assert len(got) == len(list(cyclic)) == math.ceil(epochs * rows / size)
    order = []
    for minibatch in got:
        b = minibatch.policy_batches[DEFAULT_MODULE_ID]
        assert len(b) == size and minibatch.env_steps() == size
        row = b["row"]
        torch.testing.assert_close(b[Columns.OBS][OBS][:, 2], row.float())  # rows aligned
        torch.testing.assert_close(b[Columns.OBS][CONTEXT], -row.float())
        np.testing.assert_array_equal(b["np"], row.numpy())
        order.extend(row.tolist())
    # passes laid end to end, each a permutation of all rows; not the identity order
    for start in range(0, len(order) - rows + 1, rows):
        assert sorted(order[start : start + rows]) == list(range(rows))
    assert order[:rows] != list(range(rows)) or rows < size


def test_indexed_minibatches_flag_only_the_last():
    cyclic = MiniBatchCyclicIterator(_batch(100), num_epochs=3, minibatch_size=32)
    ours = IndexedMinibatches.replacing(cyclic)
    flags = [ours.on_last for _ in ours]
    assert flags == [False] * (len(flags) - 1) + [True] and not ours.on_last


def test_foreach_clip_matches_rllibs_per_tensor_clip():
    torch.manual_seed(0)
    grads = {i: torch.randn(5, 3) * scale for i, scale in enumerate([0.01, 1.0, 50.0])}
    theirs = {k: v.clone() for k, v in grads.items()}
    clip_gradients(grads, grad_clip=0.5, grad_clip_by="norm")
    rllib_clip_gradients(theirs, grad_clip=0.5, grad_clip_by="norm")
    for k in grads:
        torch.testing.assert_close(grads[k], theirs[k])


def test_non_finite_gradients_are_zeroed_as_rllib_does():
    finite = [torch.ones(3), torch.zeros(2, 2)]
    assert not zero_non_finite(finite)
    bad = [torch.tensor([1.0, float("nan"), 2.0]), torch.tensor([float("inf"), 3.0]), None]
    want = [b.nan_to_num() for b in bad if b is not None]
    assert zero_non_finite(bad)
    for got, expected in zip(bad[:2], want, strict=True):
        torch.testing.assert_close(got, expected)


def test_a_ppo_iteration_reports_the_last_minibatchs_loss_statistics(ray_local):
    job = load_job(JOBS / "dummy-cartpole.yaml")
    contexts = sample_contexts(job.contexts)
    config = build_algorithm_config(job=job, contexts=contexts, algorithm="ppo")
    config.reporting(min_sample_timesteps_per_iteration=0)
    algo = config.build_algo()
    try:
        stats = algo.train()["learners"][DEFAULT_MODULE_ID]
    finally:
        algo.stop()
    for key in ("policy_loss", "vf_loss", "entropy", "vf_explained_var", "total_loss"):
        assert np.isfinite(stats[key]), key
    assert stats["entropy"] > 0


class _PerMinibatchStepsLearner(PPOLearner):
    """ctxtree's learner logging the steps trained per minibatch, as RLlib's does."""

    _log_steps_trained_metrics = Learner._log_steps_trained_metrics


STEP_KEYS = {
    DEFAULT_MODULE_ID: [
        "num_module_steps_trained",
        "num_module_steps_trained_lifetime",
        "module_train_batch_size_mean",
        "weights_seq_no",
    ],
    ALL_MODULES: [
        "num_module_steps_trained",
        "num_module_steps_trained_lifetime",
        "num_env_steps_trained",
        "num_env_steps_trained_lifetime",
    ],
}


def test_steps_trained_logged_once_per_update_sum_as_per_minibatch(ray_local):
    """One log per update gives the same sums and mean minibatch size as one per minibatch."""
    job = load_job(JOBS / "dummy-cartpole.yaml")
    contexts = sample_contexts(job.contexts)
    reported = []
    for learner_class in (PPOLearner, _PerMinibatchStepsLearner):
        config = build_algorithm_config(job=job, contexts=contexts, algorithm="ppo", seed=3)
        config.training(learner_class=learner_class)
        algo = config.build_algo()
        try:
            results = [algo.train()["learners"] for _ in range(2)]
        finally:
            algo.stop()
        reported.append(
            [{(g, k): r[g][k] for g, keys in STEP_KEYS.items() for k in keys} for r in results]
        )
    ours, rllibs = reported
    assert ours == rllibs
    assert ours[0][(DEFAULT_MODULE_ID, "module_train_batch_size_mean")] == config.minibatch_size
    first, second = (r[(ALL_MODULES, "num_module_steps_trained_lifetime")] for r in ours)
    assert second == 2 * first > 0
