"""F1 (paper Figure 3, Equation 2): the critic is V(s, c) = phi_s(s)^T phi_c(c).

phi_s and phi_c are separate MLP towers with output size q (``embedding_dim``), evaluated
together with batched matmuls (:class:`~ctxtree.models.networks.TwoTowers`). The context
tower's output phi_c(c) is the context embedding Algorithm 1 clusters:
:meth:`F1Module.context_embeddings` computes it for raw context vectors, deterministically
and without an env, from a live module or one restored with ``RLModule.from_checkpoint``.

Two metrics are offered. ``"raw"`` is phi_c(c) itself, as the paper writes it. ``"value"``
(the default) is phi_c(c) @ L with L L^T = E_s[phi_s(s) phi_s(s)^T], the second moment of the
state embeddings over the states the critic was trained on (a running average kept in the
module's state dict). Then ||e(c_i) - e(c_j)||^2 = E_s[(V(s, c_i) - V(s, c_j))^2]: distances
are mean squared value differences, and directions of phi_c that no state's value reads
(left at their random initialisation, since no gradient reaches them) are ignored.
"""

from __future__ import annotations

import numpy as np
import torch

from ctxtree.models.contextual_module import MODEL_DEFAULTS, ContextualModule
from ctxtree.models.networks import TwoTowers

STATE_TOWER, CONTEXT_TOWER = 0, 1


class F1Module(ContextualModule):
    """Algorithm 1's module: the F0 actor and the factorised critic."""

    def _build_critic(self) -> None:
        q = int(self.config_dict().get("embedding_dim", MODEL_DEFAULTS.embedding_dim))
        self.towers = TwoTowers(
            (self.obs_dim, self.ctx_dim), self.hidden, q, activation=self.activation
        )
        # Running (bias-corrected) average of phi_s phi_s^T over training states.
        self.register_buffer("state_moment", torch.zeros(q, q))
        self.register_buffer("state_moment_weight", torch.zeros(()))

    def critic_attributes(self) -> list[str]:
        return ["towers"]

    def phi_s(self, state: torch.Tensor) -> torch.Tensor:
        """State embedding of already-scaled states."""
        return self.towers.tower(STATE_TOWER, state)

    def phi_c(self, context: torch.Tensor) -> torch.Tensor:
        """Context embedding of already-standardised contexts."""
        return self.towers.tower(CONTEXT_TOWER, context)

    def _critic_embeddings(self, state: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
        """phi_s(s) and phi_c(c) stacked (B x 2 x q).

        Every forward in training mode (the learner's minibatches and its GAE pass over the
        whole batch) also updates the running E[phi_s phi_s^T] of the value metric, so the
        metric follows the states the critic is trained on; inference and evaluation
        forwards (eval mode) do not touch it.
        """
        phi_s, phi_c = self.towers.both(state, context)
        if self.training:
            self._track_state_moment(phi_s.detach())
        return torch.stack([phi_s, phi_c], dim=-2)

    def _value_head(self, embeddings: torch.Tensor) -> torch.Tensor:
        """<phi_s(s), phi_c(c)>."""
        return (embeddings[..., 0, :] * embeddings[..., 1, :]).sum(dim=-1)

    @torch.no_grad()
    def _track_state_moment(self, phi_s: torch.Tensor, decay: float = 0.99) -> None:
        """Update the running E[phi_s phi_s^T] with a batch of state embeddings.

        An exponential average (decay 0.99 per training forward) that forgets the states of
        early, poorer policies; ``state_moment_weight`` is the same average of 1, so
        ``state_moment / state_moment_weight`` is bias-corrected from the first batch on.
        """
        batch_moment = phi_s.T @ phi_s / max(1, phi_s.shape[0])
        self.state_moment.mul_(decay).add_(batch_moment, alpha=1 - decay)
        self.state_moment_weight.mul_(decay).add_(1 - decay)

    def value_metric(self) -> torch.Tensor:
        """L with L L^T = E_s[phi_s phi_s^T] (identity before any training state was seen)."""
        q = self.state_moment.shape[0]
        if float(self.state_moment_weight) <= 0:
            return torch.eye(q)
        moment = self.state_moment / self.state_moment_weight
        # A jitter of 1e-6 of the mean eigenvalue keeps the factorisation defined when some
        # direction of phi_s is (numerically) never used.
        return torch.linalg.cholesky(moment + 1e-6 * torch.eye(q) * moment.trace() / q)

    @torch.no_grad()
    def context_embeddings(self, contexts: np.ndarray, *, metric: str = "value") -> np.ndarray:
        """Embeddings of raw context vectors (N x d) -> N x q float32 array.

        Args:
            metric: "value" (phi_c(c) @ L, distances = mean squared value differences) or
                "raw" (phi_c(c) as in the paper); see the module docstring.

        Standardises with the statistics stored in the module (the node's context set).

        Raises:
            RuntimeError: on an inference-only copy (env runners' modules carry no critic).
        """
        if self.inference_only:
            raise RuntimeError(
                "an inference-only module has no critic (phi_c); use the "
                "learner's module or one loaded from a checkpoint"
            )
        x = torch.as_tensor(np.asarray(contexts, dtype=np.float32).reshape(-1, self.ctx_dim))
        was_training = self.training
        self.eval()
        try:
            emb = self.phi_c(self.context_norm(x))
            if metric == "value":
                emb = emb @ self.value_metric()
            elif metric != "raw":
                raise ValueError(f"metric must be 'value' or 'raw', not {metric!r}")
            return emb.numpy().astype(np.float32)
        finally:
            self.train(was_training)
