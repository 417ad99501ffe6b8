"""What F0 and F1 share: the Dict-observation actor on concat(state, context), target nets.

Subclasses add a critic (``_build_critic``, ``_critic_embeddings``, ``_value_head``). The
actor is the paper's F0 actor in both. ``_forward_train`` computes the inputs once for actor
and critic and hands the critic's embeddings (what its value head reads: F0's last hidden
layer, F1's phi_s and phi_c) to the loss under ``Columns.EMBEDDINGS``, as RLlib's own
modules do; RLlib's PPO, APPO and ctxtree's A2C learners pass them back to
``compute_values``, so the critic runs once per minibatch. ``model_config`` keys:
``hidden``, ``activation``, ``embedding_dim`` (F1; defaults: :class:`ModelConfig`),
``context_mean``/``context_std`` (statistics of the node's context set) and optionally
``obs_scale`` (per-dimension divisor of the state, for envs with large raw states).
"""

from __future__ import annotations

import abc
import math
from typing import Any, cast

import gymnasium as gym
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
from ray.rllib.utils.annotations import override

from ctxtree.config.training import ModelConfig
from ctxtree.envs.base import CONTEXT, OBS
from ctxtree.models.networks import GaussianActor, Standardize, mlp

torch.set_num_threads(1)  # one intra-op thread per process (also inside Ray workers)
MODEL_DEFAULTS = ModelConfig()


class ContextualModule(TorchRLModule, ValueFunctionAPI, TargetNetworkAPI, InferenceOnlyAPI):
    """Base RLModule: actor pi(a | s, c) on the Dict observation ``{"obs", "context"}``."""

    @override(TorchRLModule)
    def setup(self) -> None:
        cfg = self.config_dict()
        space = cast(gym.spaces.Dict, self.observation_space)
        self.obs_dim = math.prod(cast(tuple[int, ...], space[OBS].shape))
        self.ctx_dim = int(cast(tuple[int, ...], space[CONTEXT].shape)[0])
        self.hidden = list(cfg.get("hidden", MODEL_DEFAULTS.hidden))
        self.activation = cfg.get("activation", MODEL_DEFAULTS.activation)
        self.context_norm = Standardize(
            cfg.get("context_mean", [0.0] * self.ctx_dim),
            cfg.get("context_std", [1.0] * self.ctx_dim),
        )
        scale = cfg.get("obs_scale")
        self.obs_norm = Standardize([0.0] * self.obs_dim, scale) if scale else torch.nn.Identity()
        self.actor = self._build_actor(cfg.get("action_std", MODEL_DEFAULTS.action_std))
        if not self.inference_only:
            self._build_critic()

    @override(torch.nn.Module)
    def train(self, mode: bool = True) -> ContextualModule:
        """``nn.Module.train``, a no-op when this module last set itself to ``mode``.

        RLlib switches the mode around every forward (eval per env step, train per
        minibatch); the recursive switch over all submodules cost about 0.1 ms each time.
        Switch submodules only through this module (nothing in ctxtree does otherwise).
        """
        if self.__dict__.get("_mode_set") is mode:
            return self
        super().train(mode)
        self.__dict__["_mode_set"] = mode
        return self

    def config_dict(self) -> dict[str, Any]:
        """``model_config`` as the dict :func:`ctxtree.training.algorithm.module_spec` built."""
        return dict(cast(dict[str, Any], self.model_config or {}))

    def _build_actor(self, action_std: str) -> torch.nn.Module:
        """The actor MLP; for Box actions with ``action_std="free"``, a Gaussian head whose
        log-std is one parameter per action dimension rather than an output of the MLP."""
        width = self._action_dist_width()
        free = action_std == "free" and isinstance(self.action_space, gym.spaces.Box)
        net = mlp(
            self.obs_dim + self.ctx_dim,
            self.hidden,
            width // 2 if free else width,
            activation=self.activation,
            out_gain=0.01,
        )
        return GaussianActor(net) if free else net

    def _action_dist_width(self) -> int:
        """Width of ACTION_DIST_INPUTS: logits, or mean and log-std of a diagonal Gaussian."""
        space = self.action_space
        if isinstance(space, gym.spaces.Discrete):
            return int(space.n)
        return 2 * math.prod(cast(gym.spaces.Box, space).shape)

    @abc.abstractmethod
    def _build_critic(self) -> None:
        """Create the critic's parameters (not built for inference-only copies)."""

    def _inputs(self, batch: dict[str, Any]) -> tuple[torch.Tensor, torch.Tensor]:
        """Scaled state and standardised context from a batch's Dict observation."""
        obs = batch[Columns.OBS]
        state = self.obs_norm(obs[OBS].reshape(obs[OBS].shape[0], -1).float())
        return state, self.context_norm(obs[CONTEXT].float())

    @abc.abstractmethod
    def _critic_embeddings(self, state: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
        """What the critic's value head reads, for scaled states and standardised contexts."""

    @abc.abstractmethod
    def _value_head(self, embeddings: torch.Tensor) -> torch.Tensor:
        """V(s, c) from :meth:`_critic_embeddings`."""

    def values(self, state: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
        """V(s, c) of scaled states and standardised contexts."""
        return self._value_head(self._critic_embeddings(state, context))

    @override(TorchRLModule)
    def _forward(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        state, context = self._inputs(batch)
        return {Columns.ACTION_DIST_INPUTS: self.actor(torch.cat([state, context], dim=-1))}

    @override(TorchRLModule)
    def _forward_train(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        """Actor outputs, plus the critic's embeddings so the loss need not recompute them."""
        state, context = self._inputs(batch)
        return {
            Columns.ACTION_DIST_INPUTS: self.actor(torch.cat([state, context], dim=-1)),
            Columns.EMBEDDINGS: self._critic_embeddings(state, context),
        }

    @override(ValueFunctionAPI)
    def compute_values(self, batch: dict[str, Any], embeddings: Any = None) -> torch.Tensor:
        """V(s, c) for every row of the batch.

        ``embeddings``, when given, are the critic embeddings :meth:`_forward_train` computed.
        """
        if embeddings is None:
            embeddings = self._critic_embeddings(*self._inputs(batch))
        return self._value_head(embeddings)

    # -- TargetNetworkAPI (APPO) ---------------------------------------------------------
    @override(TargetNetworkAPI)
    def make_target_networks(self) -> None:
        self._target_actor = make_target_network(self.actor)

    @override(TargetNetworkAPI)
    def get_target_network_pairs(self) -> list[tuple[torch.nn.Module, torch.nn.Module]]:
        return [(self.actor, self._target_actor)]

    @override(TargetNetworkAPI)
    def forward_target(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        state, context = self._inputs(batch)
        logits = self._target_actor(torch.cat([state, context], dim=-1))
        return {TARGET_NETWORK_ACTION_DIST_INPUTS: logits}

    # -- InferenceOnlyAPI ----------------------------------------------------------------
    @override(InferenceOnlyAPI)
    def get_non_inference_attributes(self) -> list[str]:
        return [*self.critic_attributes(), "_target_actor"]

    @abc.abstractmethod
    def critic_attributes(self) -> list[str]:
        """Names of the critic's sub-modules (left out of inference-only copies)."""
