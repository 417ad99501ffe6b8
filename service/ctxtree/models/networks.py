"""Small torch building blocks shared by the F0 and F1 modules."""

from __future__ import annotations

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


class Standardize(nn.Module):
    """``(x - mean) / std`` with statistics fixed at construction and saved in the state dict.

    The statistics are those of the node's own context set, so a checkpoint alone reproduces
    the module's inputs (and hence its embeddings). Constant features get std 1.
    """

    def __init__(self, mean: list[float], std: list[float]) -> None:
        super().__init__()
        std_arr = np.asarray(std, dtype=np.float32)
        std_arr = np.where(std_arr > 1e-8, std_arr, 1.0)
        self.register_buffer("mean", torch.as_tensor(np.asarray(mean, dtype=np.float32)))
        self.register_buffer("std", torch.as_tensor(std_arr))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std
