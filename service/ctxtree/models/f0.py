"""F0 (paper Figure 1): actor and critic are MLPs on concat(state, context)."""

from __future__ import annotations

import torch

from ctxtree.models.contextual_module import ContextualModule
from ctxtree.models.networks import mlp


class F0Module(ContextualModule):
    """pi_base / pi_direct-cluster module: V(s, c) = MLP([s, c])."""

    def _build_critic(self) -> None:
        self.critic = mlp(self.obs_dim + self.ctx_dim, self.hidden, 1, activation=self.activation)

    def critic_attributes(self) -> list[str]:
        return ["critic"]

    def _critic_embeddings(self, state: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
        """The critic MLP's last hidden layer on [s, c]."""
        return self.critic[:-1](torch.cat([state, context], dim=-1))

    def _value_head(self, embeddings: torch.Tensor) -> torch.Tensor:
        """The critic's output layer."""
        return self.critic[-1](embeddings).squeeze(-1)
