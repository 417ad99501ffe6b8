"""Exploring actions and their log-probabilities, drawn as RLlib's distribution classes draw them.

Per vector step the env runner draws one action per sub-env from the module's exploration
distribution. RLlib's ``TorchCategorical`` / ``TorchDiagGaussian`` wrap a
``torch.distributions`` object built for every call; on ctxtree's 4-16 rows that
construction, not the arithmetic, was most of the draw (measured: 68 -> 46 us per draw for a
Categorical, 58 -> 36 us for a diagonal Gaussian). :func:`draw` computes the same tensors
with the same random calls in the same order (``torch.multinomial`` on the normalised
probabilities; ``torch.normal(loc, scale)``), so a seed draws exactly the actions and
log-probabilities RLlib's classes would (tested); any other distribution class goes through
RLlib's own ``sample`` and ``logp``.
"""

from __future__ import annotations

import math
from typing import NamedTuple, cast

import torch
from ray.rllib.core.distribution.distribution import Distribution
from ray.rllib.core.distribution.torch.torch_distribution import (
    TorchCategorical,
    TorchDiagGaussian,
)

LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))


class Draw(NamedTuple):
    """Sampled actions and their log-probabilities under the distribution they came from."""

    actions: torch.Tensor
    logp: torch.Tensor


def draw(dist_cls: type[Distribution], inputs: torch.Tensor) -> Draw:
    """One exploring draw per row of ``inputs`` (the module's ``ACTION_DIST_INPUTS``)."""
    if dist_cls is TorchCategorical:
        return _categorical(inputs)
    if dist_cls is TorchDiagGaussian:
        return _diag_gaussian(inputs)
    dist = dist_cls.from_logits(inputs)
    actions = cast(torch.Tensor, dist.sample())
    return Draw(actions, cast(torch.Tensor, dist.logp(actions)))


def _categorical(logits: torch.Tensor) -> Draw:
    """``torch.distributions.Categorical(logits=...)``'s ``sample()`` and ``log_prob``."""
    normalised = logits - logits.logsumexp(dim=-1, keepdim=True)
    probs = torch.softmax(normalised, dim=-1)
    actions = torch.multinomial(probs, 1, True).T.reshape(logits.shape[:-1])
    logp = normalised.gather(-1, actions.unsqueeze(-1)).squeeze(-1)
    return Draw(actions, logp)


def _diag_gaussian(inputs: torch.Tensor) -> Draw:
    """``Normal(mean, exp(log_std))``'s ``sample()`` and ``log_prob`` summed over dimensions."""
    loc, log_std = inputs.chunk(2, dim=-1)
    scale = log_std.exp()
    actions = torch.normal(loc, scale)
    logp = -((actions - loc) ** 2) / (2 * scale**2) - scale.log() - LOG_SQRT_2PI
    return Draw(actions, logp.sum(-1))
