"""Which policy acts for which context: one router for every method that owns several policies.

A training context goes to the policy whose cluster holds it (matched on its observed vector,
as the paper routes); a context never seen in training goes where the method's rule for
unseen contexts sends it: the nearest centroid (pi_direct-cluster), the tree's descent
(pi_algo1, :class:`ctxtree.tree.composite.CompositePolicy`), the true group (the oracle) or
the single policy (pi_base).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ctxtree.envs.contexts import ContextSet


class UnseenRule(Protocol):
    """Policy keys for context vectors that no training cluster holds."""

    def __call__(self, observed: np.ndarray, groups: np.ndarray | None) -> np.ndarray: ...


@dataclass(frozen=True)
class NearestCentroid:
    """The policy whose centroid is nearest, in the space the clustering ran in."""

    keys: Sequence[str]
    centroids: np.ndarray
    """k x q centres, one per key."""
    space: Callable[[np.ndarray], np.ndarray]
    """Maps N x d context vectors into the centroids' space."""

    def __call__(self, observed: np.ndarray, groups: np.ndarray | None) -> np.ndarray:
        z = np.asarray(self.space(observed))
        centres = np.asarray(self.centroids, dtype=z.dtype)
        nearest = ((z[:, None, :] - centres[None]) ** 2).sum(-1).argmin(axis=1)
        return np.array([self.keys[j] for j in nearest], dtype=object)


@dataclass(frozen=True)
class ByGroup:
    """The policy of the context's true group (the oracle's rule; needs declared groups)."""

    key_of_group: Mapping[str, str]

    def __call__(self, observed: np.ndarray, groups: np.ndarray | None) -> np.ndarray:
        if groups is None:
            raise ValueError("routing by true group needs the contexts' groups")
        return np.array([self.key_of_group[g] for g in groups], dtype=object)


@dataclass(frozen=True)
class Single:
    """Always the same policy."""

    key: str

    def __call__(self, observed: np.ndarray, groups: np.ndarray | None) -> np.ndarray:
        return np.full(len(observed), self.key, dtype=object)


@dataclass(frozen=True)
class Router:
    """Training contexts by membership, every other context by ``unseen``."""

    known: Mapping[bytes, str]
    """float32 bytes of a training context's observed vector -> its policy key."""
    unseen: UnseenRule
    context_dim: int

    @classmethod
    def of_members(
        cls, *, contexts: ContextSet, owner: Mapping[int, str], unseen: UnseenRule
    ) -> Router:
        """A router over ``contexts`` whose ids ``owner`` maps to policy keys."""
        known = {
            contexts.observed[i].tobytes(): owner[int(c)]
            for i, c in enumerate(contexts.ids)
            if int(c) in owner
        }
        return cls(known=known, unseen=unseen, context_dim=contexts.observed.shape[1])

    def route(self, observed: np.ndarray, groups: np.ndarray | None = None) -> np.ndarray:
        """The policy key of each context vector (N x d); ``groups`` for group rules."""
        observed = np.asarray(observed, dtype=np.float32).reshape(-1, self.context_dim)
        out = np.empty(len(observed), dtype=object)
        unknown = []
        for i, vec in enumerate(observed):
            key = self.known.get(vec.tobytes())
            if key is None:
                unknown.append(i)
            else:
                out[i] = key
        if unknown:
            rows = np.array(unknown)
            out[rows] = self.unseen(observed[rows], None if groups is None else groups[rows])
        return out

    def route_set(self, contexts: ContextSet) -> np.ndarray:
        """The policy key of each context of a context set."""
        return self.route(contexts.observed, contexts.groups)
