"""SIGINT and SIGTERM end a run cleanly: Tune's trials stop and save, one line says how to
resume, and the process exits 130 / 143 (``ray job stop`` sends SIGTERM).

While :func:`catching` is active (``ctxtree run``), both signals are ctxtree's. Inside Tune's
loop (:func:`tune_running`) the first one asks Tune for its own graceful stop (SIGUSR1: the
trials stop, the experiment state is saved) and :class:`Interrupted` is raised once ``fit``
returns; outside it, :class:`Interrupted` is raised at once. Either way the tree's store was
written atomically after every change, so a rerun resumes without retraining finished nodes.
Ray's ``ray.init`` installs its own SIGTERM handler, so :func:`rearm` runs after it.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator
from typing import Any

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(Exception):
    """The run was stopped by a signal."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


class _State:
    active = False
    in_tune = False
    signum: int | None = None


def _handler(signum: int, frame: Any) -> None:
    first = _State.signum is None
    if first:
        _State.signum = signum
    if _State.in_tune and first:
        os.kill(os.getpid(), signal.SIGUSR1)  # Tune's graceful stop (trials stopped, saved)
        return
    raise Interrupted(_State.signum or signum)


def rearm() -> None:
    """Install ctxtree's handlers again (after a library replaced them), when catching."""
    if _State.active and threading.current_thread() is threading.main_thread():
        for sig in SIGNALS:
            signal.signal(sig, _handler)


@contextlib.contextmanager
def catching() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`Interrupted` (see the module doc) in the body."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = {sig: signal.getsignal(sig) for sig in SIGNALS}
    old_env = os.environ.get("TUNE_DISABLE_SIGINT_HANDLER")
    os.environ["TUNE_DISABLE_SIGINT_HANDLER"] = "1"  # Tune's SIGINT handler would hide it
    _State.active, _State.signum = True, None
    rearm()
    try:
        yield
    finally:
        _State.active = False
        for sig, handler in before.items():
            signal.signal(sig, handler)
        if old_env is None:
            os.environ.pop("TUNE_DISABLE_SIGINT_HANDLER", None)
        else:
            os.environ["TUNE_DISABLE_SIGINT_HANDLER"] = old_env


@contextlib.contextmanager
def tune_running() -> Iterator[None]:
    """Around a Tuner's ``fit``: a signal stops Tune gracefully, then raises here."""
    _State.in_tune = True
    try:
        yield
    finally:
        _State.in_tune = False
    if _State.active and _State.signum is not None:
        raise Interrupted(_State.signum)
