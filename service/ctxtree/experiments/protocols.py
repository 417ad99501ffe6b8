"""The two evaluation protocols, run for one method of one cell, and the routing it used.

- **paired**: a common episode set (context id + initial-state seed, stratified by true
  group; see :func:`ctxtree.training.rollout.paired_episode_set`) shared by every method; each
  method routes each episode's context to its own policy.
- **paper** (Section V): every policy runs ``n_mc`` episodes on contexts drawn at random
  (with replacement) from its own cluster; the composite is the size-weighted mean.

Both run on the training contexts and, when asked, on held-out contexts (a fresh sample from
the same distribution) routed through the method's rule for unseen contexts.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ctxtree.envs import ContextualEnv
from ctxtree.envs.contexts import ContextSet
from ctxtree.experiments.baselines import MethodPolicy, load_algo1, load_baseline
from ctxtree.training.rollout import Episode, episode_envs, run_episodes


@dataclass(frozen=True)
class EvalRequest:
    """What to evaluate: one method's run dir, the context sets and the episode sets."""

    method: str
    run_dir: str
    family: str
    max_episode_steps: int | None
    splits: dict[str, dict[str, Any]]
    """split name ("train", "held_out") -> ContextSet payload."""
    paired: dict[str, list[Episode]]
    """split name -> the common paired episode set."""
    n_mc: int
    seed: int


@dataclass
class EvalResult:
    """Episode rows (both protocols) and cluster rows (which policy owns which context)."""

    method: str
    env_steps: int
    wall_s: float
    episodes: list[dict[str, Any]] = field(default_factory=list)
    clusters: list[dict[str, Any]] = field(default_factory=list)


def load_method(method: str, run_dir: str) -> MethodPolicy:
    """The trained method behind a name."""
    return load_algo1(run_dir) if method == "algo1" else load_baseline(method, run_dir)


def _run_routed(
    method: MethodPolicy, envs: list[ContextualEnv], episodes: list[Episode], keys: np.ndarray
) -> np.ndarray:
    """Returns of ``episodes``, each played by the policy of its key (one policy at a time)."""
    returns = np.zeros(len(episodes))
    for key in dict.fromkeys(keys.tolist()):
        rows = np.flatnonzero(keys == key)
        act = method.policy(key).act
        returns[rows] = run_episodes(act, envs, [episodes[i] for i in rows])
    return returns


def _rows(protocol, split, episodes, keys, returns, contexts) -> list[dict[str, Any]]:
    group = dict(zip(contexts.ids.tolist(), _groups(contexts), strict=True))
    return [
        {
            "protocol": protocol,
            "split": split,
            "policy": str(k),
            "context_id": ep.context_id,
            "group": group[ep.context_id],
            "episode_seed": ep.seed,
            "return": float(r),
        }
        for ep, k, r in zip(episodes, keys, returns, strict=True)
    ]


def _groups(contexts: ContextSet) -> list[str | None]:
    return [None] * len(contexts) if contexts.groups is None else contexts.groups.tolist()


def paper_episodes(clusters: dict[str, np.ndarray], *, n_mc: int, seed: int) -> dict:
    """Per policy key: ``n_mc`` episodes on contexts drawn with replacement from its cluster."""
    out = {}
    for key, members in clusters.items():
        rng = np.random.default_rng([seed, zlib.crc32(key.encode())])
        ids = rng.choice(members, size=n_mc, replace=True)
        seeds = rng.integers(0, 2**31 - 1, size=n_mc)
        out[key] = [Episode(int(c), int(s)) for c, s in zip(ids, seeds, strict=True)]
    return out


def evaluate_method(req: EvalRequest) -> EvalResult:
    """Both protocols for one method, on every split; no Ray needed."""
    import torch

    torch.set_num_threads(1)
    method = load_method(req.method, req.run_dir)
    result = EvalResult(method=req.method, env_steps=method.env_steps, wall_s=method.wall_s)
    for split, payload in req.splits.items():
        contexts = ContextSet.from_payload(payload)
        envs = episode_envs(
            family=req.family, contexts=contexts, max_episode_steps=req.max_episode_steps
        )
        keys_all = method.route(contexts)
        result.clusters += [
            {"split": split, "context_id": int(c), "policy": str(k), "group": g}
            for c, k, g in zip(contexts.ids, keys_all, _groups(contexts), strict=True)
        ]
        key_of = dict(zip(contexts.ids.tolist(), keys_all.tolist(), strict=True))
        paired = req.paired[split]
        keys = np.array([key_of[e.context_id] for e in paired], dtype=object)
        returns = _run_routed(method, envs, paired, keys)
        result.episodes += _rows("paired", split, paired, keys, returns, contexts)
        owned = {k: contexts.ids[keys_all == k] for k in dict.fromkeys(keys_all.tolist())}
        for key, eps in paper_episodes(owned, n_mc=req.n_mc, seed=req.seed).items():
            keys = np.full(len(eps), key, dtype=object)
            returns = _run_routed(method, envs, eps, keys)
            result.episodes += _rows("paper", split, eps, keys, returns, contexts)
    return result
