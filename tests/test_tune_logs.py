"""Tune's log records about a storage fault stay off the console; other errors do not."""

from __future__ import annotations

import logging

from ctxtree.tree.tune_logs import StorageNoise


def test_tunes_storage_fault_records_are_dropped_and_others_kept():
    def record(msg: str, exc: BaseException | None = None) -> logging.LogRecord:
        info = (type(exc), exc, None) if exc else None
        return logging.LogRecord("ray.tune", logging.ERROR, __file__, 1, msg, None, info)

    noise = StorageNoise()
    assert noise.filter(record("Trials did not complete: [t1]"))  # no fault seen yet: kept
    assert noise.filter(record("Trial task failed", ValueError("a bug in the trainable")))
    full = OSError(28, "No space left on device")
    assert not noise.filter(record("Trial task failed for trial t1", full))
    assert not noise.filter(record("Saving experiment state failed: [Errno 28] No space left"))
    assert not noise.filter(record("Trials did not complete: [t1]"))  # its consequence
    assert noise.filter(record("Trial task failed", KeyError("node")))  # other errors still shown
    assert noise.dropped == 3
