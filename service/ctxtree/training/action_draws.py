"""Exploring actions and their log-probabilities, as RLlib's distribution classes give them.

Per vector step the env runner draws one action per sub-env from the module's exploration
distribution. RLlib's ``TorchCategorical`` / ``TorchDiagGaussian`` build a
``torch.distributions`` object per call, and the log-probability is a dozen more small
kernels; on ctxtree's 4-16 rows per step those per-call costs, not the arithmetic, were most
of the draw. Here a step makes only the random draw itself, with the same random calls in
the same order (``torch.multinomial`` on the normalised probabilities; ``torch.normal(loc,
scale)``), and the log-probabilities of a whole chunk of steps come in one call afterwards:
element-wise the same arithmetic, so a seed gives exactly the actions and log-probabilities
RLlib's classes would (tested bit for bit). Any other distribution class uses RLlib's own
``sample`` and ``logp``.
"""

from __future__ import annotations

import math
from typing import cast

import torch
from ray.rllib.core.distribution.distribution import Distribution
from ray.rllib.core.distribution.torch.torch_distribution import (
    TorchCategorical,
    TorchDiagGaussian,
)

LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))


def sample_actions(dist_cls: type[Distribution], inputs: torch.Tensor) -> torch.Tensor:
    """One exploring action per row of ``inputs`` (the module's ``ACTION_DIST_INPUTS``)."""
    if dist_cls is TorchCategorical:
        probs = torch.softmax(_normalised(inputs), dim=-1)
        return torch.multinomial(probs, 1, True).T.reshape(inputs.shape[:-1])
    if dist_cls is TorchDiagGaussian:
        loc, log_std = inputs.chunk(2, dim=-1)
        return torch.normal(loc, log_std.exp())
    return cast(torch.Tensor, dist_cls.from_logits(inputs).sample())


def log_probs(
    dist_cls: type[Distribution], inputs: torch.Tensor, actions: torch.Tensor
) -> torch.Tensor:
    """log pi(action | inputs) per row: what ``dist_cls.from_logits(inputs).logp`` gives.

    Rows are independent, so a chunk of steps stacked along the first axis gives each step's
    values exactly.
    """
    if dist_cls is TorchCategorical:
        return _normalised(inputs).gather(-1, actions.long().unsqueeze(-1)).squeeze(-1)
    if dist_cls is TorchDiagGaussian:  # torch.distributions.Normal.log_prob, summed
        loc, log_std = inputs.chunk(2, dim=-1)
        scale = log_std.exp()
        logp = -((actions - loc) ** 2) / (2 * scale**2) - scale.log() - LOG_SQRT_2PI
        return logp.sum(-1)
    return cast(torch.Tensor, dist_cls.from_logits(inputs).logp(actions))


def _normalised(logits: torch.Tensor) -> torch.Tensor:
    """Log-probabilities from logits, as ``torch.distributions.Categorical`` normalises them."""
    return logits - logits.logsumexp(dim=-1, keepdim=True)
