"""One writer per run directory: a lease (``lease.json``) taken before anything is written.

The lease names its holder (host, pid, start time, a random token) and carries a heartbeat
that a daemon thread renews every :data:`HEARTBEAT_S` seconds. A second writer (``ctxtree
run``, ``report``) on a held directory is refused with one line naming the holder and how to
take over; readers (``status``, ``tree``, ``serve``) take no lease. A lease whose heartbeat is
older than the timeout (``CTXTREE_LEASE_TIMEOUT``, default :data:`TIMEOUT_S` s), or whose
holder is a process of this host that no longer exists, is stale and taken over with a
warning, so a run killed on another machine does not lock its directory for good.

Taking the lease is atomic on local disk (an exclusive create, ``O_CREAT | O_EXCL``). Object
stores reached through pyarrow have no create-only put, so there the lease is written and
read back after a pause of :data:`SETTLE_S` s: the writer whose token is read back holds it.
That narrows, but does not close, the window in which two writers starting within the same
second both believe they hold it (documented in docs/deploy.md).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import socket
import threading
import time
import uuid
from collections.abc import Iterator
from dataclasses import asdict, dataclass

import pyarrow.fs as pafs

from ctxtree.config import ConfigError
from ctxtree.console import log
from ctxtree.run_dir import LEASE_FILE, RunDir

HEARTBEAT_S = 10.0
TIMEOUT_S = 120.0
SETTLE_S = 1.0
TIMEOUT_ENV = "CTXTREE_LEASE_TIMEOUT"


@dataclass(frozen=True)
class Lease:
    """Who holds a run directory, since when, and when it last said so."""

    host: str
    pid: int
    started: float
    heartbeat: float
    token: str
    command: str

    def age(self, now: float | None = None) -> float:
        """Seconds since the last heartbeat."""
        return (time.time() if now is None else now) - self.heartbeat

    def holder_gone(self) -> bool:
        """The holder is a process of this host that no longer runs."""
        if self.host != socket.gethostname():
            return False
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return True
        except PermissionError:
            return False
        return False

    def describe(self) -> str:
        since = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(self.started))
        return (
            f"host {self.host} pid {self.pid} ({self.command}) since {since}, last heartbeat "
            f"{self.age():.0f} s ago"
        )


def timeout_s() -> float:
    """The heartbeat age after which a lease is stale."""
    return float(os.environ.get(TIMEOUT_ENV, TIMEOUT_S))


def read_lease(run: RunDir) -> Lease | None:
    """The lease on ``run``, if any (an unreadable one counts as none)."""
    if not run.exists(LEASE_FILE):
        return None
    try:
        return Lease(**run.read_json(LEASE_FILE))
    except (ConfigError, TypeError):
        return None


def _new_lease(command: str) -> Lease:
    now = time.time()
    return Lease(socket.gethostname(), os.getpid(), now, now, uuid.uuid4().hex, command)


def _create_exclusive(run: RunDir, lease: Lease) -> bool:
    """Write the lease only if none exists; True when this writer holds it now."""
    blob = json.dumps(asdict(lease), indent=2).encode()
    local = run.local_path()
    run.fs.create_dir(run.root, recursive=True)
    if local is not None:
        try:
            fd = os.open(local / LEASE_FILE, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            return False
        with os.fdopen(fd, "wb") as out:
            out.write(blob)
        return True
    if run.exists(LEASE_FILE):  # object storage: write, wait, read back (see module doc)
        return False
    run.write_json(LEASE_FILE, asdict(lease))
    time.sleep(SETTLE_S)
    held = read_lease(run)
    return held is not None and held.token == lease.token


def acquire(run: RunDir, *, command: str, take_over: bool = False) -> Lease:
    """Take the lease on ``run`` before anything is written there.

    Raises:
        ConfigError: naming ``--run-dir``, the holder and how to take over, when another
            writer holds a lease that is not stale.
    """
    lease = _new_lease(command)
    for _ in range(3):
        if _create_exclusive(run, lease):
            return lease
        held = read_lease(run)
        if held is None:
            continue  # released (or unreadable) meanwhile
        stale = held.age() > timeout_s() or held.holder_gone()
        if not (stale or take_over):
            raise ConfigError(
                "--run-dir",
                run.uri,
                f"is held by another writer: {held.describe()}; wait for it to end, stop it, "
                f"or take over with --take-over (a lease is stale after {timeout_s():.0f} s "
                "without a heartbeat)",
            )
        why = "taken over (--take-over)" if take_over and not stale else "stale"
        log(f"lease on {run.uri} {why}, was {held.describe()}", level=logging.WARNING)
        with contextlib.suppress(FileNotFoundError, OSError):
            run.fs.delete_file(run.path(LEASE_FILE))
    raise ConfigError("--run-dir", run.uri, "could not take its lease (another writer races)")


def release(run: RunDir, lease: Lease) -> None:
    """Give the lease back, if this writer still holds it (and the store can be reached: a
    lease left behind goes stale and is taken over)."""
    run = RunDir(run.uri, retry_s=0)  # an exit does not wait for the store
    with contextlib.suppress(OSError):
        held = read_lease(run)
        if held is not None and held.token == lease.token:
            run.fs.delete_file(run.path(LEASE_FILE))


def _beat(run: RunDir, lease: Lease, stop: threading.Event) -> None:
    """Renew the heartbeat until ``stop`` is set (or the lease was taken over)."""
    while not stop.wait(HEARTBEAT_S):
        try:
            held = read_lease(run)
        except OSError:  # the store cannot be reached now: beat again later
            continue
        if held is None or held.token != lease.token:
            log(f"lease on {run.uri} lost: another writer took it over", level=logging.WARNING)
            return
        with contextlib.suppress(OSError, ConfigError):
            run.write_json(LEASE_FILE, {**asdict(lease), "heartbeat": time.time()})


@contextlib.contextmanager
def holding(run_dir: str, *, command: str, take_over: bool = False) -> Iterator[Lease]:
    """Hold the lease on ``run_dir`` for the body (with a heartbeat), then release it."""
    run = RunDir(run_dir)
    new = run.fs.get_file_info(run.root).type == pafs.FileType.NotFound
    lease = acquire(run, command=command, take_over=take_over)
    stop = threading.Event()
    beat = threading.Thread(target=_beat, args=(run, lease, stop), daemon=True, name="lease")
    beat.start()
    try:
        yield lease
    finally:
        stop.set()
        release(run, lease)
        with contextlib.suppress(OSError):
            if new and not run.entries():  # refused before writing: leave no empty directory
                run.fs.delete_dir(run.root)
