"""Fault injection for tests and drills, in one place: off unless an environment variable
switches it on, so the modules that do the work carry one call and no test logic."""

from __future__ import annotations

import os

NODES_ENV = "CTXTREE_FAULT_NODES"
"""Comma-separated tree node ids whose trials raise as they start."""


def fail_if_injected(node_id: str) -> None:
    """Raise when ``node_id`` is one of ``$CTXTREE_FAULT_NODES`` (a trial that fails)."""
    if node_id in os.environ.get(NODES_ENV, "").split(","):
        raise RuntimeError(f"fault injected into node {node_id} ({NODES_ENV})")
