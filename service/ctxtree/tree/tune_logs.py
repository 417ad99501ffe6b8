"""Tune's own log lines about a storage fault, kept off the console while an experiment runs.

A full disk or an unreachable object store makes Tune log each failed trial with its
traceback, each failed save of the experiment's state, and the trials that did not complete;
ctxtree says the same in one line of its own (exit 2 or 75, or a retry warning while an outage
is waited out). Records of other errors pass unchanged; with ``--verbose`` everything does.
"""

from __future__ import annotations

import contextlib
import logging
import traceback
from collections.abc import Iterator

from ctxtree.console import LOGGER
from ctxtree.storage_errors import storage_fault

CONSEQUENCES = ("Trials did not complete",)
"""Tune's summary lines that, after a storage fault, only repeat it."""


class StorageNoise(logging.Filter):
    """Drops Tune's records whose message or exception is a storage fault (and their summary)."""

    def __init__(self) -> None:
        super().__init__()
        self.dropped = 0

    def filter(self, record: logging.LogRecord) -> bool:
        text = record.getMessage()
        if record.exc_info and record.exc_info[1] is not None:
            text += "".join(traceback.format_exception(record.exc_info[1]))
        if storage_fault(text) is not None or (self.dropped and text.startswith(CONSEQUENCES)):
            self.dropped += 1
            return False
        return True


@contextlib.contextmanager
def storage_noise_muted() -> Iterator[StorageNoise | None]:
    """Around a Tune experiment: Ray's console handlers drop Tune's storage-fault records."""
    if LOGGER.isEnabledFor(logging.DEBUG):  # --verbose: Tune's lines too
        yield None
        return
    noise = StorageNoise()
    handlers = list(logging.getLogger("ray").handlers)
    for handler in handlers:
        handler.addFilter(noise)
    try:
        yield noise
    finally:
        for handler in handlers:
            handler.removeFilter(noise)
