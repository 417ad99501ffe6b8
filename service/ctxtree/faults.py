"""Fault injection for tests and drills, in one place: off unless an environment variable
switches it on, so the modules that do the work carry one call and no test logic."""

from __future__ import annotations

import errno
import os

NODES_ENV = "CTXTREE_FAULT_NODES"
"""Comma-separated tree node ids whose trials raise as they start."""
FULL_NODES_ENV = "CTXTREE_FAULT_FULL_NODES"
"""Comma-separated tree node ids whose trials find the storage full as they start (a full disk
where no small disk can be mounted)."""


def fail_if_injected(node_id: str) -> None:
    """Raise when ``node_id`` is one of ``$CTXTREE_FAULT_NODES`` (a trial that fails) or
    ``$CTXTREE_FAULT_FULL_NODES`` (OSError ENOSPC: the storage's fault, not the node's)."""
    if node_id in os.environ.get(NODES_ENV, "").split(","):
        raise RuntimeError(f"fault injected into node {node_id} ({NODES_ENV})")
    if node_id in os.environ.get(FULL_NODES_ENV, "").split(","):
        raise OSError(errno.ENOSPC, f"No space left on device (injected, {FULL_NODES_ENV})")
