"""Minibatches cut from one train batch by index, the count and order rule RLlib's own.

RLlib's ``MiniBatchCyclicIterator`` slices a ``SampleBatch`` per minibatch (and reshuffles it
by copying every column when a pass wraps), about 0.3 ms of Python per minibatch on a small
network, as much as the optimizer step. Here the whole update's row order is drawn up front
(one permutation per pass over the batch, passes laid end to end, minibatches taken in turn
across pass boundaries as RLlib's cyclic iterator does), every column is gathered in that
order once per update, and each minibatch is a slice of it (a view per column). The number
of minibatches is RLlib's (``num_total_minibatches``).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import torch
import tree  # dm-tree, RLlib's own dependency
from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch
from ray.rllib.utils.minibatch_utils import MiniBatchCyclicIterator


class IndexedMinibatches:
    """``num_total_minibatches`` minibatches of ``minibatch_size`` rows of each module's batch.

    ``on_last`` is True while the last minibatch is being used: per-minibatch metrics with a
    window of one (RLlib's loss statistics) need computing only then.
    """

    def __init__(
        self,
        batch: MultiAgentBatch,
        *,
        minibatch_size: int,
        num_total_minibatches: int,
        shuffle: bool,
    ) -> None:
        self._batch = batch
        self._minibatch_size = minibatch_size
        self._total = num_total_minibatches
        self._shuffle = shuffle
        self.on_last = False

    @property
    def earlier_rows(self) -> int:
        """Rows of all minibatches but the last (they are all ``minibatch_size`` rows)."""
        return (self._total - 1) * self._minibatch_size

    @classmethod
    def replacing(cls, cyclic: MiniBatchCyclicIterator) -> IndexedMinibatches | None:
        """The same minibatches as RLlib's ``cyclic`` would give, or None where it must stay.

        Batches sliced by sequence (recurrent modules, time-ranked APPO batches) keep RLlib's.
        """
        batch: MultiAgentBatch = cyclic._batch
        if any(b._slice_seq_lens_in_B for b in batch.policy_batches.values()):
            return None
        return cls(
            batch,
            minibatch_size=cyclic._minibatch_size,
            num_total_minibatches=cyclic._num_total_minibatches,
            shuffle=cyclic._shuffle_batch_per_epoch,
        )

    def _row_order(self, rows: int) -> torch.Tensor:
        """Rows for all minibatches: whole passes over the batch, each freshly permuted."""
        passes = math.ceil(self._total * self._minibatch_size / rows)
        if not self._shuffle:
            return torch.arange(rows).repeat(passes)
        return torch.cat([torch.randperm(rows) for _ in range(passes)])

    def __iter__(self) -> Iterator[MultiAgentBatch]:
        size = self._minibatch_size
        columns = {
            mid: _take(dict(b), self._row_order(len(b))[: self._total * size])
            for mid, b in self._batch.policy_batches.items()
        }
        for i in range(self._total):
            self.on_last = i == self._total - 1
            rows = slice(i * size, (i + 1) * size)
            minibatch = {mid: SampleBatch(_rows(c, rows)) for mid, c in columns.items()}
            yield MultiAgentBatch(minibatch, env_steps=size)
        self.on_last = False


def _take(columns: dict[str, Any], rows: torch.Tensor) -> dict[str, Any]:
    """Every (possibly nested) column at ``rows``; numpy columns are indexed by numpy."""
    numpy_rows = rows.numpy()

    def take(column: Any) -> Any:
        return column[rows] if isinstance(column, torch.Tensor) else column[numpy_rows]

    return {key: tree.map_structure(take, column) for key, column in columns.items()}


def _rows(columns: dict[str, Any], rows: slice) -> dict[str, Any]:
    """Every (possibly nested) column's ``rows``: views, no copies (dm-tree only for nested
    columns: per flat column it cost more than the slice)."""

    def cut(column: Any) -> Any:
        return column[rows]

    return {
        key: cut(column) if hasattr(column, "shape") else tree.map_structure(cut, column)
        for key, column in columns.items()
    }
