"""A trained F0/F1 module as a plain, batched, greedy policy: no Ray, no env runner.

Reproduces what RLlib's env runner does with ``explore=False``: forward_inference, the
deterministic action distribution (argmax / Gaussian mean), and for Box actions RLlib's
unsquashing from [-1, 1] to the action space (``normalize_actions=True``, RLlib's default).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Protocol, cast

import gymnasium as gym
import numpy as np
import pyarrow.fs as pafs
import torch
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.rl_module import RLModule
from ray.rllib.utils.spaces.space_utils import unsquash_action

from ctxtree.envs.base import CONTEXT, OBS, ContextualEnv
from ctxtree.models.contextual_module import ContextualModule
from ctxtree.models.f1 import F1Module
from ctxtree.run_dir import resolve
from ctxtree.training.rollout import Episode, run_episodes

MODULE_SUBPATH = Path("learner_group") / "learner" / "rl_module" / "default_policy"


class Policy(Protocol):
    """What every ctxtree policy offers: greedy actions for a batch of states and contexts."""

    def act(self, obs: np.ndarray, context: np.ndarray) -> np.ndarray: ...


def require_checkpoint(path: str | Path) -> tuple[pafs.FileSystem, str]:
    """The filesystem and path of a checkpoint directory that exists.

    Raises:
        ValueError: naming the checkpoint, when it is not there (deleted or moved).
    """
    fs, inside = resolve(path)
    if fs.get_file_info(inside).type != pafs.FileType.Directory:
        raise ValueError(f"checkpoint {path} does not exist (deleted or moved?)")
    return fs, inside


def load_module(path: str | Path | None) -> ContextualModule:
    """Restore an F0/F1 module from an Algorithm checkpoint dir or a module dir (no Ray).

    ``path`` is a local path or a URI on object storage (see :func:`ctxtree.run_dir.resolve`).

    Raises:
        ValueError: for a node without a checkpoint (None), a checkpoint that is not there,
            or a module that is not ctxtree's.
    """
    if path is None:
        raise ValueError("no checkpoint: the policy was never trained")
    fs, inside = require_checkpoint(path)
    module_dir = f"{inside.rstrip('/')}/{MODULE_SUBPATH.as_posix()}"
    if fs.get_file_info(module_dir).type == pafs.FileType.Directory:
        inside = module_dir
    module = RLModule.from_checkpoint(inside, filesystem=fs)
    if not isinstance(module, ContextualModule):
        raise ValueError(f"{path}: holds a {type(module).__name__}, not a ctxtree module")
    return module


def load_f1(path: str | Path | None) -> F1Module:
    """Restore an F1 module (one whose critic embeds contexts), as :func:`load_module`."""
    module = load_module(path)
    if not isinstance(module, F1Module):
        raise ValueError(f"{path}: holds a {type(module).__name__}; embeddings need F1")
    return module


class GreedyPolicy:
    """Deterministic actions of a contextual RLModule for batches of (state, context)."""

    def __init__(self, module: ContextualModule) -> None:
        self.module = module
        self.action_space = cast(gym.Space, module.action_space)
        self._dist = module.get_inference_action_dist_cls()
        module.eval()

    @classmethod
    def load(cls, path: str | Path | None) -> GreedyPolicy:
        """From an Algorithm checkpoint dir or a module dir."""
        return cls(load_module(path))

    @torch.no_grad()
    def act(self, obs: np.ndarray, context: np.ndarray) -> np.ndarray:
        """Greedy actions for a batch: ``obs`` (B x state...) and ``context`` (B x d)."""
        batch = {
            Columns.OBS: {
                OBS: torch.as_tensor(np.asarray(obs, dtype=np.float32)),
                CONTEXT: torch.as_tensor(np.asarray(context, dtype=np.float32)),
            }
        }
        out = self.module.forward_inference(batch)
        dist = self._dist.from_logits(out[Columns.ACTION_DIST_INPUTS]).to_deterministic()
        actions = cast(torch.Tensor, dist.sample()).numpy()
        if isinstance(self.action_space, gym.spaces.Box):
            actions = np.stack([unsquash_action(a, self.action_space) for a in actions])
        return actions


def act_routed(
    policy_of: Callable[[str], Policy], obs: np.ndarray, context: np.ndarray, keys: np.ndarray
) -> np.ndarray:
    """Actions of a batch whose row i is played by ``policy_of(keys[i])``, one call per key."""
    actions: np.ndarray | None = None
    for key in dict.fromkeys(keys.tolist()):
        rows = keys == key
        part = policy_of(key).act(obs[rows], context[rows])
        if actions is None:
            actions = np.zeros((len(obs), *part.shape[1:]), dtype=part.dtype)
        actions[rows] = part
    return actions if actions is not None else np.zeros(0)


def greedy_returns(
    policy: GreedyPolicy, env: ContextualEnv, *, episodes: int, seed: int
) -> np.ndarray:
    """Undiscounted returns of ``episodes`` greedy episodes on randomly drawn contexts,
    episode i reset with seed ``seed + i``."""
    return run_episodes(policy.act, env, [Episode(None, seed + i) for i in range(episodes)])
