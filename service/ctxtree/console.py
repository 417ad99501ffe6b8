"""Progress lines for people: timestamped, on stderr (results go to stdout); no Ray import."""

from __future__ import annotations

import sys
import time


def log(message: str) -> None:
    """Progress goes to stderr (results go to stdout)."""
    print(f"[ctxtree {time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)
