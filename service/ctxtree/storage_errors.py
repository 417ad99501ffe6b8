"""What a storage error means (full, or unreachable) and how long an unreachable one is waited out.

Both are the storage's fault, not the run's: the run stops with what was stored intact, and the
rerun resumes it (the CLI's exit codes and Tune's trial errors are read through these).
"""

from __future__ import annotations

import errno
import logging
import os
import time
from collections.abc import Callable
from typing import Any

from ctxtree.console import log

FULL = (errno.ENOSPC, errno.EDQUOT)
FULL_TEXT = ("No space left on device", "Disk quota exceeded", "[Errno 28]")
UNAVAILABLE_TEXT = (
    "NETWORK_CONNECTION",
    "Could not connect to server",
    "Couldn't connect to server",
    "Connection refused",
    "SERVICE_UNAVAILABLE",
    "Connection reset by peer",
)
"""What pyarrow's S3/GCS filesystems (and Tune through them) say when the store is down."""
RETRY_ENV = "CTXTREE_STORAGE_RETRY_S"
RETRY_S = 300.0
"""How long a run directory's reads and writes wait out an unavailable store (default)."""


class StorageFull(Exception):
    """The run's storage is full: what was stored stays intact; free space and rerun."""


class StorageUnavailable(Exception):
    """The run's storage could not be reached for longer than the retries wait: what was
    stored stays intact; rerun once it is back."""


def storage_full(err: BaseException | str | None) -> bool:
    """Whether an error (or a trial's error text) says the storage is full."""
    if err is None:
        return False
    if isinstance(err, OSError) and err.errno in FULL:
        return True
    return any(t in str(err) for t in FULL_TEXT)


def storage_unavailable(err: BaseException | str | None) -> bool:
    """Whether an error (or a trial's error text) says the storage could not be reached."""
    return err is not None and any(t in str(err) for t in UNAVAILABLE_TEXT)


def storage_fault(err: BaseException | str | None) -> Exception | None:
    """:class:`StorageFull` or :class:`StorageUnavailable` for an error that is the
    storage's fault, not the run's (None otherwise)."""
    if storage_full(err):
        return StorageFull(_first_line(err))
    if storage_unavailable(err):
        return StorageUnavailable(_first_line(err))
    return None


def _first_line(err: BaseException | str | None) -> str:
    lines = str(err).strip().splitlines()
    return next((line for line in reversed(lines) if "Error" in line), lines[-1] if lines else "")


def retrying(operation: Callable[[], Any], *, what: str, seconds: float | None = None) -> Any:
    """``operation()``, retried with backoff while the store is unavailable, for up to
    ``seconds`` (None: ``$CTXTREE_STORAGE_RETRY_S``, else 300): an outage shorter than that
    costs a wait only.

    Raises:
        OSError: the operation's own error, once retrying is over (or at once when it is not
            the store being unavailable).
    """
    if seconds is None:
        seconds = float(os.environ.get(RETRY_ENV, RETRY_S))
    deadline = time.monotonic() + seconds
    delay, warned = 0.5, False
    while True:
        try:
            return operation()
        except OSError as err:
            if not storage_unavailable(err) or time.monotonic() + delay > deadline:
                raise
            if not warned:
                note = f"storage unavailable ({what}); retrying: {_first_line(err)}"
                log(note, level=logging.WARNING)
                warned = True
            time.sleep(delay)
            delay = min(2 * delay, 10.0)
