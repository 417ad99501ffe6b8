"""Playing episodes: the seeded, stratified episode set every method shares, and a batched
greedy runner over contextual envs (acting needs no statistics)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ctxtree.envs import env_config, make_env
from ctxtree.envs.base import CONTEXT, OBS, ContextualEnv
from ctxtree.envs.contexts import ContextSet

SLOTS = 32
"""Episodes run in lockstep (one batched forward pass per step)."""


@dataclass(frozen=True)
class Episode:
    """One evaluation episode: which context, and the seed of its initial state."""

    context_id: int | None
    """None: the env draws the context at random, as in training."""
    seed: int


def paired_episode_set(
    context_ids: np.ndarray, groups: np.ndarray | None, *, episodes: int, seed: int
) -> list[Episode]:
    """A stratified, seeded set of episodes shared by every method.

    Episodes are split across strata (the true groups when declared, else one stratum) in
    proportion to their sizes, and within a stratum contexts are drawn without replacement
    (cycling when there are more episodes than contexts).
    """
    rng = np.random.default_rng(seed)
    labels = np.zeros(len(context_ids), dtype=object) if groups is None else groups
    strata = list(dict.fromkeys(labels.tolist()))
    sizes = np.array([np.sum(labels == s) for s in strata], dtype=np.float64)
    counts = np.floor(episodes * sizes / sizes.sum()).astype(int)
    counts[np.argsort(-(episodes * sizes / sizes.sum() - counts))[: episodes - counts.sum()]] += 1
    chosen: list[int] = []
    for stratum, count in zip(strata, counts, strict=True):
        members = context_ids[labels == stratum]
        order = np.concatenate([rng.permutation(members) for _ in range(-(-count // len(members)))])
        chosen += order[:count].tolist()
    seeds = rng.integers(0, 2**31 - 1, size=len(chosen))
    return [Episode(int(c), int(s)) for c, s in zip(chosen, seeds, strict=True)]


def episode_envs(
    *, family: str, contexts: ContextSet, max_episode_steps: int | None, slots: int = SLOTS
) -> list[ContextualEnv]:
    """``slots`` identical envs of ``family`` on ``contexts``, for :func:`run_episodes`."""
    cfg = env_config(family=family, contexts=contexts, max_episode_steps=max_episode_steps)
    return [make_env(cfg) for _ in range(slots)]


def run_episodes(
    act: Callable[[np.ndarray, np.ndarray], np.ndarray],
    envs: ContextualEnv | Sequence[ContextualEnv],
    episodes: Sequence[Episode],
) -> np.ndarray:
    """Undiscounted returns of greedy episodes, each pinned to its context and seed.

    With several envs, that many episodes run in lockstep and ``act`` gets them as one batch;
    each episode's trajectory depends only on its own context, seed and the policy, so the
    returns are those of running the episodes one by one.

    Args:
        act: batched ``act(obs, context)`` (B x ..., B x d) -> B actions.
        envs: one :class:`ctxtree.envs.ContextualEnv` or several identical ones (slots).
    """
    slots = [envs] if isinstance(envs, ContextualEnv) else list(envs)
    returns = np.zeros(len(episodes))
    queue = iter(range(len(episodes)))
    running: dict[int, tuple[int, dict]] = {}  # slot -> (episode index, last obs)

    def start(slot: int) -> None:
        i = next(queue, None)
        if i is None:
            return
        ep = episodes[i]
        pin = None if ep.context_id is None else {"context_id": ep.context_id}
        obs, _ = slots[slot].reset(seed=ep.seed, options=pin)
        running[slot] = (i, obs)

    for slot in range(len(slots)):
        start(slot)
    while running:
        order = list(running)
        obs = np.stack([running[k][1][OBS] for k in order])
        ctx = np.stack([running[k][1][CONTEXT] for k in order])
        actions = act(obs, ctx)
        for slot, action in zip(order, actions, strict=True):
            i = running.pop(slot)[0]
            nxt, reward, terminated, truncated, _ = slots[slot].step(action)
            returns[i] += reward
            if terminated or truncated:
                start(slot)
            else:
                running[slot] = (i, nxt)
    return returns
