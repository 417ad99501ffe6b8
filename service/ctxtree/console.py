"""Progress lines for people through ``logging`` (logger ``ctxtree``): timestamped, on stderr
(results go to stdout); ``--quiet`` keeps warnings only, ``--verbose`` adds debug lines.
No Ray import."""

from __future__ import annotations

import logging
import sys

LOGGER = logging.getLogger("ctxtree")
FORMAT = "[ctxtree %(asctime)s] %(levelprefix)s%(message)s"
PREFIX = {logging.WARNING: "warning: ", logging.ERROR: "error: ", logging.CRITICAL: "error: "}


class _Formatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        record.levelprefix = PREFIX.get(record.levelno, "")
        return super().format(record)


class _Stderr(logging.StreamHandler):
    """Writes to whatever ``sys.stderr`` is when a line is emitted (tests swap it)."""

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:
        pass


def configure(level: int = logging.INFO) -> None:
    """One stderr handler for ctxtree's lines at ``level`` (idempotent: reconfigures)."""
    LOGGER.handlers.clear()
    handler = _Stderr()
    handler.setFormatter(_Formatter(FORMAT, datefmt="%H:%M:%S"))
    LOGGER.addHandler(handler)
    LOGGER.setLevel(level)
    LOGGER.propagate = False


def log(message: str, *, level: int = logging.INFO) -> None:
    """A progress line (a warning with ``level=logging.WARNING``); set up on first use."""
    if not LOGGER.handlers:
        configure()
    LOGGER.log(level, message)
