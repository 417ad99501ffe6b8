"""Checkpoints you can trust: a SHA-256 of every checkpoint file, recorded when the node is
stored and verified before a policy is loaded, and an optional HMAC over the run's record.

RLlib checkpoints are pickles: loading one from a directory someone else can write runs
their code. Each trained node stores ``checkpoint_sha256``, the SHA-256 over its checkpoint's
files (relative path and content hash of each, sorted), computed by the driver as it records
the trial. Before ``serve`` or ``report`` loads a checkpoint the digest is computed again; a
changed, corrupted or swapped checkpoint is refused with one line. With a key in
``CTXTREE_SIGNING_KEY``, every write of the tree also writes ``manifest.json``: an HMAC-SHA256
over (node id, checkpoint location, digest) of every node, and loading refuses a run whose
manifest is missing or does not match. Without a key, the digests guard against corruption
and swaps, not against someone who can rewrite nodes.parquet as well (docs/deploy.md).
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
from collections.abc import Iterable

import pyarrow.fs as pafs

from ctxtree.config import ConfigError
from ctxtree.run_dir import resolve

KEY_ENV = "CTXTREE_SIGNING_KEY"
MANIFEST_FILE = "manifest.json"
CHUNK = 1 << 20


def checkpoint_digest(location: str) -> str:
    """SHA-256 over every file of a checkpoint directory (paths and contents)."""
    fs, root = resolve(location)
    root = root.rstrip("/")
    files = [
        info
        for info in fs.get_file_info(pafs.FileSelector(root, recursive=True))
        if info.type == pafs.FileType.File
    ]
    outer = hashlib.sha256()
    for info in sorted(files, key=lambda i: i.path):
        inner = hashlib.sha256()
        with fs.open_input_stream(info.path) as src:
            while chunk := src.read(CHUNK):
                inner.update(chunk)
        outer.update(f"{info.path[len(root) + 1 :]}\0{inner.hexdigest()}\n".encode())
    return outer.hexdigest()


def verify_checkpoint(location: str, expected: str | None, *, node_id: str) -> None:
    """Refuse a checkpoint whose files differ from what was recorded.

    Raises:
        ConfigError: naming the node and the checkpoint, when the digest differs (or was
            never recorded while a signing key is set).
    """
    if expected is None:
        if signing_key() is not None:
            raise ConfigError(
                "checkpoint", location, f"node {node_id} has no recorded digest (unsigned run)"
            )
        return
    if checkpoint_digest(location) != expected:
        raise ConfigError(
            "checkpoint",
            location,
            f"of node {node_id} differs from the digest recorded when it was trained "
            "(corrupted, changed or swapped); refusing to load it",
        )


def signing_key() -> bytes | None:
    key = os.environ.get(KEY_ENV)
    return key.encode() if key else None


def manifest_signature(entries: Iterable[tuple[str, str | None, str | None]], key: bytes) -> str:
    """HMAC-SHA256 over sorted (node id, checkpoint location, digest) rows."""
    blob = json.dumps(sorted([list(e) for e in entries]), separators=(",", ":")).encode()
    return hmac.new(key, blob, hashlib.sha256).hexdigest()


def check_signature(
    entries: Iterable[tuple[str, str | None, str | None]], manifest: dict | None, *, run: str
) -> None:
    """With a signing key set, refuse a run whose manifest is missing or does not match."""
    key = signing_key()
    if key is None:
        return
    if manifest is None:
        raise ConfigError(
            "run_dir", run, f"has no {MANIFEST_FILE}: unsigned, refused ({KEY_ENV} set)"
        )
    if not hmac.compare_digest(manifest.get("hmac_sha256", ""), manifest_signature(entries, key)):
        raise ConfigError(
            "run_dir", run, f"{MANIFEST_FILE} does not match its nodes (mis-signed or changed)"
        )
