"""What F0 and F1 share: the Dict-observation actor on concat(state, context), target nets.

Subclasses add a critic (``_build_critic``, ``_values``). The actor is the paper's F0 actor
in both. ``_forward_train`` computes the inputs once for actor and critic and hands the
values to the loss under ``Columns.EMBEDDINGS`` (``compute_values`` returns them when
given). ``model_config`` keys: ``hidden``, ``activation``, ``embedding_dim`` (F1),
``context_mean``/``context_std`` (statistics of the node's context set) and optionally
``obs_scale`` (per-dimension divisor of the state, for envs with large raw states).
"""

from __future__ import annotations

import abc
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from ray.rllib.core.columns import Columns
from ray.rllib.core.learner.utils import make_target_network
from ray.rllib.core.rl_module.apis import (
    TARGET_NETWORK_ACTION_DIST_INPUTS,
    InferenceOnlyAPI,
    TargetNetworkAPI,
    ValueFunctionAPI,
)
from ray.rllib.core.rl_module.torch import TorchRLModule

from ctxtree.envs.base import CONTEXT, OBS
from ctxtree.models.networks import Standardize, mlp

torch.set_num_threads(1)  # one intra-op thread per process (also inside Ray workers)


class ContextualModule(TorchRLModule, ValueFunctionAPI, TargetNetworkAPI, InferenceOnlyAPI):
    """Base RLModule: actor pi(a | s, c) on the Dict observation ``{"obs", "context"}``."""

    def setup(self) -> None:
        cfg = self.model_config
        obs_space = self.observation_space[OBS]
        self.obs_dim = int(np.prod(obs_space.shape))
        self.ctx_dim = int(self.observation_space[CONTEXT].shape[0])
        self.hidden = list(cfg.get("hidden", [64, 64]))
        self.activation = cfg.get("activation", "tanh")
        self.context_norm = Standardize(
            cfg.get("context_mean", [0.0] * self.ctx_dim),
            cfg.get("context_std", [1.0] * self.ctx_dim),
        )
        scale = cfg.get("obs_scale")
        self.obs_norm = Standardize([0.0] * self.obs_dim, scale) if scale else torch.nn.Identity()
        self.actor = mlp(
            self.obs_dim + self.ctx_dim,
            self.hidden,
            self._action_dist_width(),
            activation=self.activation,
            out_gain=0.01,
        )
        if not self.inference_only:
            self._build_critic()

    def _action_dist_width(self) -> int:
        """Width of ACTION_DIST_INPUTS: logits, or mean and log-std of a diagonal Gaussian."""
        if isinstance(self.action_space, gym.spaces.Discrete):
            return int(self.action_space.n)
        return 2 * int(np.prod(self.action_space.shape))

    @abc.abstractmethod
    def _build_critic(self) -> None:
        """Create the critic's parameters (not built for inference-only copies)."""

    def _inputs(self, batch: dict[str, Any]) -> tuple[torch.Tensor, torch.Tensor]:
        """Scaled state and standardised context from a batch's Dict observation."""
        obs = batch[Columns.OBS]
        state = self.obs_norm(obs[OBS].reshape(obs[OBS].shape[0], -1).float())
        return state, self.context_norm(obs[CONTEXT].float())

    @abc.abstractmethod
    def _values(self, state: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
        """V(s, c) of scaled states and standardised contexts."""

    def _forward(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        state, context = self._inputs(batch)
        return {Columns.ACTION_DIST_INPUTS: self.actor(torch.cat([state, context], dim=-1))}

    def _forward_train(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        """Actor outputs, plus V(s, c) under EMBEDDINGS so the loss need not recompute them."""
        state, context = self._inputs(batch)
        return {
            Columns.ACTION_DIST_INPUTS: self.actor(torch.cat([state, context], dim=-1)),
            Columns.EMBEDDINGS: self._values(state, context),
        }

    def compute_values(self, batch: dict[str, Any], embeddings: Any = None) -> torch.Tensor:
        """V(s, c) for every row of the batch (ValueFunctionAPI).

        ``embeddings``, when given, are the values :meth:`_forward_train` already computed.
        """
        if embeddings is not None:
            return embeddings
        return self._values(*self._inputs(batch))

    # -- TargetNetworkAPI (APPO) ---------------------------------------------------------
    def make_target_networks(self) -> None:
        self._target_actor = make_target_network(self.actor)

    def get_target_network_pairs(self) -> list[tuple[torch.nn.Module, torch.nn.Module]]:
        return [(self.actor, self._target_actor)]

    def forward_target(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        state, context = self._inputs(batch)
        logits = self._target_actor(torch.cat([state, context], dim=-1))
        return {TARGET_NETWORK_ACTION_DIST_INPUTS: logits}

    # -- InferenceOnlyAPI ----------------------------------------------------------------
    def get_non_inference_attributes(self) -> list[str]:
        return [*self.critic_attributes(), "_target_actor"]

    @abc.abstractmethod
    def critic_attributes(self) -> list[str]:
        """Names of the critic's sub-modules (left out of inference-only copies)."""
