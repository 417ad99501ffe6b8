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

from ctxtree.training.action_draws import draw


def rllib_draw(dist_cls: type[TorchDistribution], inputs: torch.Tensor, **kwargs):
    dist = dist_cls.from_logits(inputs, **kwargs)
    actions = dist.sample()
    return actions, dist.logp(actions)


@pytest.mark.parametrize(
    ("dist_cls", "width"), [(TorchCategorical, 3), (TorchCategorical, 2), (TorchDiagGaussian, 2)]
)
@pytest.mark.parametrize("rows", [1, 4, 16])
def test_same_seed_same_actions_and_logp_as_rllib(dist_cls, width, rows):
    inputs = torch.randn(rows, width, generator=torch.Generator().manual_seed(rows)) * 3
    for seed in range(5):
        torch.manual_seed(seed)
        expected_actions, expected_logp = rllib_draw(dist_cls, inputs)
        expected_next = torch.rand(3)  # where RLlib's draw leaves the generator
        torch.manual_seed(seed)
        actions, logp = draw(dist_cls, inputs)
        assert actions.dtype == expected_actions.dtype
        assert torch.equal(actions, expected_actions)
        assert torch.equal(logp, expected_logp)  # bit for bit, not approximately
        assert torch.equal(torch.rand(3), expected_next)


def test_other_distributions_use_rllibs_own_sample_and_logp():
    inputs = torch.randn(4, 5)
    kwargs = {"input_lens": [2, 3]}
    torch.manual_seed(0)
    expected = rllib_draw(TorchMultiCategorical, inputs, **kwargs)

    class TwoHeads(TorchMultiCategorical):
        @classmethod
        def from_logits(cls, logits, **_):
            return TorchMultiCategorical.from_logits(logits, **kwargs)

    torch.manual_seed(0)
    actions, logp = draw(TwoHeads, inputs)
    assert torch.equal(actions, expected[0]) and torch.equal(logp, expected[1])
