"""A vector env's sampled steps as arrays, and the train batch RLlib's learner connector would
build from their episodes, built from the arrays directly.

RLlib hands a learner its samples as episodes: the env runner cuts each sub-env's steps into
``SingleAgentEpisode`` chunks, and the learner connector (``AddOneTsToEpisodesAndTruncate``,
the columns gathered back from the episodes, ``GeneralAdvantageEstimation``) turns them back
into one batch. On ctxtree's small networks those per-episode costs were a quarter of A2C's
training at 16 env copies and grew with the copies. :class:`ArrayRollout` keeps one
``sample()`` call's (step x sub-env) arrays and the episode segments in them;
:func:`train_batch` builds the same rows in the same order (each segment's steps, then one
bootstrap row holding its last observation, masked out of the loss), the same columns and
the same GAE advantages and value targets (RLlib's own ``compute_value_targets`` and
standardisation), so a learner trains on exactly the batch it would have built.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import torch
from ray.rllib.core.columns import Columns
from ray.rllib.evaluation.postprocessing import Postprocessing
from ray.rllib.utils.metrics import WEIGHTS_SEQ_NO
from ray.rllib.utils.postprocessing.value_predictions import compute_value_targets


@dataclass(frozen=True)
class Segment:
    """Steps ``start..end-1`` of sub-env ``env`` (observations ``start..end``): one episode
    chunk; ``terminated``/``truncated`` are its last step's flags."""

    env: int
    start: int
    end: int
    terminated: bool
    truncated: bool


@dataclass(frozen=True)
class ArrayRollout:
    """One ``sample()`` call of a vector env: arrays over (step, sub-env) and its segments.

    Stands in for the list of episodes an env runner returns (``env_steps``/``agent_steps``
    as episodes give them), for learners that build their batch with :func:`train_batch`.
    """

    obs: dict[str, np.ndarray]
    """(steps + 1, sub-envs, ...) per observation key."""
    actions: np.ndarray
    logp: np.ndarray
    dist_inputs: np.ndarray
    rewards: np.ndarray
    weights_seq_no: int
    segments: tuple[Segment, ...]
    steps: int
    """Real env steps (restarts of next-step autoreset are not steps)."""

    def env_steps(self) -> int:
        return self.steps

    def agent_steps(self) -> int:
        return self.steps

    def __len__(self) -> int:
        return self.steps


class _Rows(NamedTuple):
    """Per batch row of one rollout: where to read it and how its segment ends."""

    obs_t: np.ndarray
    """Observation index (the bootstrap row reads the segment's last observation)."""
    step_t: np.ndarray
    """Step index (the bootstrap row repeats the segment's last step)."""
    env: np.ndarray
    boot: np.ndarray
    """Whether the row is a bootstrap row."""
    terminated: np.ndarray
    truncated: np.ndarray
    """Set on a segment's last real row only (an unfinished segment is truncated there, as
    ``AddOneTsToEpisodesAndTruncate`` marks it)."""


def _rows(rollout: ArrayRollout) -> _Rows:
    """Every batch row of the rollout, segment by segment, in RLlib's row order."""
    parts: list[tuple[np.ndarray, ...]] = []
    for seg in rollout.segments:
        n = seg.end - seg.start
        boot = np.arange(n + 1) == n
        last = np.roll(boot, -1)
        parts.append(
            (
                np.arange(seg.start, seg.end + 1),
                np.append(np.arange(seg.start, seg.end), seg.end - 1),
                np.full(n + 1, seg.env),
                boot,
                last & seg.terminated,
                last & (seg.truncated or not seg.terminated),
            )
        )
    return _Rows(*(np.concatenate(column) for column in zip(*parts, strict=True)))


def _columns(rollouts: list[ArrayRollout]) -> dict[str, Any]:
    """Every column but the GAE results, as numpy arrays in RLlib's row order and dtypes."""
    parts: list[dict[str, Any]] = []
    for r in rollouts:
        rows = _rows(r)
        obs_t, step_t, env = rows.obs_t, rows.step_t, rows.env
        rewards = r.rewards[step_t, env].astype(np.float32)
        rewards[rows.boot] = 0.0
        parts.append(
            {
                Columns.OBS: {k: v[obs_t, env] for k, v in r.obs.items()},
                Columns.ACTIONS: r.actions[step_t, env],
                Columns.REWARDS: rewards,
                Columns.TERMINATEDS: rows.terminated,
                Columns.TRUNCATEDS: rows.truncated,
                Columns.LOSS_MASK: ~rows.boot,
                Columns.ACTION_LOGP: r.logp[step_t, env],
                Columns.ACTION_DIST_INPUTS: r.dist_inputs[step_t, env],
                WEIGHTS_SEQ_NO: np.full(len(env), r.weights_seq_no, dtype=np.int64),
            }
        )
    first = parts[0]
    columns: dict[str, Any] = {
        k: np.concatenate([p[k] for p in parts]) for k in first if k != Columns.OBS
    }
    columns[Columns.OBS] = {
        k: np.concatenate([p[Columns.OBS][k] for p in parts]) for k in first[Columns.OBS]
    }
    return columns


@torch.no_grad()
def train_batch(
    rollouts: list[ArrayRollout], *, module: Any, gamma: float, lambda_: float
) -> dict[str, Any]:
    """The train batch (torch columns) RLlib's PPO learner connector builds from the
    rollouts' episodes, with GAE advantages (standardised over the batch) and value targets.

    Args:
        module: the learner's RLModule (its ``compute_values`` gives V for every row).
    """
    columns = _columns(rollouts)
    tensors: dict[str, Any] = {
        k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in columns.items() if k != Columns.OBS
    }
    tensors[Columns.OBS] = {
        k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in columns[Columns.OBS].items()
    }
    values = module.compute_values(tensors).numpy()
    targets = compute_value_targets(
        values=values,
        rewards=columns[Columns.REWARDS],
        terminateds=columns[Columns.TERMINATEDS],
        truncateds=columns[Columns.TRUNCATEDS],
        gamma=gamma,
        lambda_=lambda_,
    )
    advantages = targets - values
    advantages = (advantages - advantages.mean()) / max(1e-4, advantages.std())
    tensors[Postprocessing.ADVANTAGES] = torch.from_numpy(advantages)
    tensors[Postprocessing.VALUE_TARGETS] = torch.from_numpy(targets)
    return tensors
