"""Small torch building blocks shared by the F0 and F1 modules."""

from __future__ import annotations

import itertools

import numpy as np
import torch
from torch import nn

ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU}


def mlp(in_dim: int, hidden: list[int], out_dim: int, *, activation: str, out_gain: float = 1.0):
    """Linear-activation stack ending in a linear layer of width ``out_dim``.

    Orthogonal initialisation (sqrt(2) gain for hidden layers, ``out_gain`` for the last one)
    as in most PPO implementations: small ``out_gain`` keeps the initial policy near uniform.
    """
    layers: list[nn.Module] = []
    width = in_dim
    for h in hidden:
        linear = nn.Linear(width, h)
        nn.init.orthogonal_(linear.weight, gain=np.sqrt(2))
        nn.init.zeros_(linear.bias)
        layers += [linear, ACTIVATIONS[activation]()]
        width = h
    last = nn.Linear(width, out_dim)
    nn.init.orthogonal_(last.weight, gain=out_gain)
    nn.init.zeros_(last.bias)
    layers.append(last)
    return nn.Sequential(*layers)


class GaussianActor(nn.Sequential):
    """An MLP for the mean of a diagonal Gaussian and a state-independent log-std parameter.

    Its output is ``concat(mean, log_std)``, the layout of RLlib's ``TorchDiagGaussian``
    inputs. As in Stable-Baselines3's default: exploration noise is learned per action
    dimension but does not vary with the state (log-std starts at ``log_std_init``). The
    layers keep ``nn.Sequential``'s state-dict keys (``0.weight``, ...) plus ``log_std``.
    """

    def __init__(self, mean: nn.Sequential, log_std_init: float = 0.0) -> None:
        super().__init__(*mean)
        out = mean[-1]
        assert isinstance(out, nn.Linear)
        self.log_std = nn.Parameter(torch.full((out.out_features,), log_std_init))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        mean = super().forward(x)
        return torch.cat([mean, self.log_std.expand_as(mean)], dim=-1)


class Standardize(nn.Module):
    """``(x - mean) / std`` with statistics fixed at construction and saved in the state dict.

    The statistics are those of the node's own context set, so a checkpoint alone reproduces
    the module's inputs (and hence its embeddings). Constant features get std 1.
    """

    mean: torch.Tensor
    std: torch.Tensor

    def __init__(self, mean: list[float], std: list[float]) -> None:
        super().__init__()
        std_arr = np.asarray(std, dtype=np.float32)
        std_arr = np.where(std_arr > 1e-8, std_arr, 1.0)
        self.register_buffer("mean", torch.as_tensor(np.asarray(mean, dtype=np.float32)))
        self.register_buffer("std", torch.as_tensor(std_arr))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std


class TwoTowers(nn.Module):
    """Two independent MLPs of equal depth and width, evaluated with batched matmuls.

    ``tower(k, x)`` is MLP_k(x); ``both(a, b)`` computes MLP_0(a) and MLP_1(b) with one
    ``baddbmm`` per layer instead of two ``Linear`` calls: the F1 critic's phi_s and phi_c
    at the cost of little more than one MLP (inputs are zero-padded to a common width; the
    padded weights never receive gradient, so the towers stay exactly independent).
    """

    def __init__(
        self, in_dims: tuple[int, int], hidden: list[int], out_dim: int, *, activation: str
    ) -> None:
        super().__init__()
        self.in_dims = in_dims
        widths = [max(in_dims), *hidden, out_dim]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for i, (w_in, w_out) in enumerate(itertools.pairwise(widths)):
            gain = np.sqrt(2) if i < len(hidden) else 1.0
            weight = torch.empty(2, w_in, w_out)
            for k in range(2):
                nn.init.orthogonal_(weight[k].T, gain=gain)  # same law as nn.Linear's layout
            self.weights.append(nn.Parameter(weight))
            self.biases.append(nn.Parameter(torch.zeros(2, 1, w_out)))
        self.act = ACTIVATIONS[activation]()

    def _pad(self, x: torch.Tensor) -> torch.Tensor:
        return nn.functional.pad(x, (0, self.weights[0].shape[1] - x.shape[-1]))

    def both(self, a: torch.Tensor, b: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(MLP_0(a), MLP_1(b)) for two batches of the same length."""
        x = torch.stack([self._pad(a), self._pad(b)])
        last = len(self.weights) - 1
        for i, (w, bias) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = torch.baddbmm(bias, x, w)
            if i < last:
                x = self.act(x)
        return x[0], x[1]

    def tower(self, k: int, x: torch.Tensor) -> torch.Tensor:
        """MLP_k(x) alone."""
        x = self._pad(x)
        last = len(self.weights) - 1
        for i, (w, bias) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = torch.addmm(bias[k], x, w[k])
            if i < last:
                x = self.act(x)
        return x
