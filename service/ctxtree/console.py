"""Progress lines for people through ``logging`` (logger ``ctxtree``): timestamped, on stderr
(results go to stdout); ``--quiet`` keeps warnings only, ``--verbose`` adds debug lines.
On a terminal a live block (:func:`live`: the tree's view) can stay under the lines,
redrawn in place. No Ray import."""

from __future__ import annotations

import contextlib
import logging
import math
import sys
from collections.abc import Callable, Iterator

LOGGER = logging.getLogger("ctxtree")
FORMAT = "[ctxtree %(asctime)s] %(levelprefix)s%(message)s"
PREFIX = {logging.WARNING: "warning: ", logging.ERROR: "error: ", logging.CRITICAL: "error: "}


class _Formatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        record.levelprefix = PREFIX.get(record.levelno, "")
        return super().format(record)


class _Stderr(logging.StreamHandler):
    """Writes to whatever ``sys.stderr`` is when a line is emitted (tests swap it), above
    the live block, if one is shown."""

    block: Callable[[], list[str]] | None = None
    shown = 0
    """Lines of the block on the terminal now."""

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:
        pass

    def emit(self, record: logging.LogRecord) -> None:
        self._erase()
        super().emit(record)
        self.draw()

    def draw(self) -> None:
        """Redraw the live block in place (nothing without one)."""
        self._erase()
        if _Stderr.block is not None:
            lines = _Stderr.block()
            sys.stderr.write("".join(f"{line}\n" for line in lines))
            sys.stderr.flush()
            _Stderr.shown = len(lines)

    def _erase(self) -> None:
        if _Stderr.shown:
            sys.stderr.write(f"\x1b[{_Stderr.shown}F\x1b[J")  # up to the block's start, clear
            _Stderr.shown = 0


def shown_return(value: float) -> str:
    """A return for a progress line, 9 wide; ``-`` where no episode ended (NaN)."""
    return f"{value:9.2f}" if math.isfinite(value) else "        -"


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


def refresh() -> None:
    """Redraw the live block (after what it shows changed)."""
    for handler in LOGGER.handlers:
        if isinstance(handler, _Stderr):
            handler.draw()


@contextlib.contextmanager
def live(block: Callable[[], list[str]]) -> Iterator[None]:
    """Keep ``block()``'s lines under the progress lines while the body runs (a terminal's
    live view); the last drawing stays when it ends."""
    if not LOGGER.handlers:
        configure()
    _Stderr.block = block
    try:
        refresh()
        yield
    finally:
        refresh()
        _Stderr.block, _Stderr.shown = None, 0
