"""Exploring draws: exactly the actions and log-probabilities RLlib's distribution classes give."""

from __future__ import annotations

import pytest
import torch
from ray.rllib.core.distribution.torch.torch_distribution import (
    TorchCategorical,
    TorchDiagGaussian,
    TorchDistribution,
    TorchMultiCategorical,
)

from ctxtree.training.action_draws import log_probs, sample_actions


def rllib_draw(dist_cls: type[TorchDistribution], inputs: torch.Tensor, **kwargs):
    dist = dist_cls.from_logits(inputs, **kwargs)
    actions = dist.sample()
    return actions, dist.logp(actions)


CASES = [
    (TorchCategorical, 3),
    (TorchCategorical, 2),
    (TorchDiagGaussian, 2),
    (TorchDiagGaussian, 6),
]


@pytest.mark.parametrize(("dist_cls", "width"), CASES)
@pytest.mark.parametrize("rows", [1, 4, 16])
def test_a_chunk_of_steps_draws_what_rllib_draws_step_by_step(dist_cls, width, rows):
    """Per step the same actions and generator state; the chunk's log-probs bit for bit."""
    steps = 7
    inputs = torch.randn(steps, rows, width, generator=torch.Generator().manual_seed(rows)) * 3
    torch.manual_seed(0)
    expected = [rllib_draw(dist_cls, x) for x in inputs]
    expected_next = torch.rand(3)  # where RLlib's draws leave the generator
    torch.manual_seed(0)
    actions = torch.stack([sample_actions(dist_cls, x) for x in inputs])
    assert torch.equal(torch.rand(3), expected_next)
    assert actions.dtype == expected[0][0].dtype
    assert torch.equal(actions, torch.stack([a for a, _ in expected]))
    flat = log_probs(  # as the env runner stacks a chunk: (step, sub-env) -> rows
        dist_cls,
        inputs.reshape(steps * rows, width),
        actions.reshape(steps * rows, *actions.shape[2:]),
    )
    assert torch.equal(flat.reshape(steps, rows), torch.stack([lp for _, lp in expected]))


def test_other_distributions_use_rllibs_own_sample_and_logp():
    inputs = torch.randn(4, 5)
    kwargs = {"input_lens": [2, 3]}
    torch.manual_seed(0)
    expected_actions, expected_logp = rllib_draw(TorchMultiCategorical, inputs, **kwargs)

    class TwoHeads(TorchMultiCategorical):
        @classmethod
        def from_logits(cls, logits, **_):
            return TorchMultiCategorical.from_logits(logits, **kwargs)

    torch.manual_seed(0)
    actions = sample_actions(TwoHeads, inputs)
    assert torch.equal(actions, expected_actions)
    assert torch.equal(log_probs(TwoHeads, inputs, actions), expected_logp)
