"""A run directory on any pyarrow filesystem: atomic files, the job it is bound to, its cells.

Every ctxtree command that stores something stores it in a run directory (a local path or a
URI pyarrow understands: ``file://``, ``s3://``, ``gs://`` ...). Files are written to a
temporary name and then moved over the old one, so readers never see a half-written file;
Parquet files carry ``ctxtree.schema_version`` metadata.

A run directory is bound to one job by ``job.json``, which is written *last* when a run
starts (:meth:`RunDir.bind`): a directory without it holds no resumable run, only what an
interrupted start left (which the next start replaces) or something that is not ctxtree's
(which is refused).
"""

from __future__ import annotations

import json
import os
import signal
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.fs as pafs
import pyarrow.parquet as pq

from ctxtree.config import ConfigError, JobConfig
from ctxtree.parquet_reads import read_parquet
from ctxtree.provenance import (
    accepted_hashes,
    environment,
    first_difference,
    resolved_settings,
    settings_hash,
)
from ctxtree.storage_errors import retrying, storage_unavailable

SCHEMA_VERSION = "1"
CORRUPT = (pa.ArrowException, json.JSONDecodeError, UnicodeDecodeError)
"""What reading a truncated, byte-flipped or foreign stored file raises (with OSError)."""
REREADS = 5
"""Reads of a file on object storage before it counts as corrupt (a read can race a replace)."""
JOB_FILE = "job.json"
LEASE_FILE = "lease.json"
"""The writer's lease (:mod:`ctxtree.lease`), taken before anything else is written."""
PROVENANCE_FILE = "provenance.json"
"""Where the run ran (:func:`ctxtree.provenance.environment`), written just before job.json."""
CELLS = "cells"
CELL_TABLES = ("episodes.parquet", "clusters.parquet", "methods.parquet")
"""An experiment cell's evaluation tables; ``methods.parquet`` is written last."""
# Files a run writes before it binds the directory to its job (see RunDir.bind).
STARTUP_FILES = frozenset(
    {
        "contexts.parquet",
        "held_out.parquet",
        "interpolation.parquet",
        "extrapolation.parquet",
        "nodes.parquet",
        "members.parquet",
        "embeddings.parquet",
        "history.parquet",
        PROVENANCE_FILE,
        LEASE_FILE,
        "manifest.json",
    }
)
# Fault injection for tests and drills: SIGKILL this process right after it writes this file.
KILL_AFTER_WRITE_ENV = "CTXTREE_KILL_AFTER_WRITE"


def _as_uri(path: str) -> str:
    return path if "://" in path else Path(path).resolve().as_uri()


# pyarrow filesystems' type names whose URI scheme differs.
_SCHEMES = {"gcs": "gs"}


def resolve(location: str | Path) -> tuple[pafs.FileSystem, str]:
    """The filesystem and path inside it of a local path or a URI (``s3://``, ``gs://``)."""
    return pafs.FileSystem.from_uri(_as_uri(str(location)))


def location_of(path: str, fs: pafs.FileSystem) -> str:
    """``path`` inside ``fs`` as ctxtree stores it: a local path, or a URI on object storage.

    Tune's checkpoints name a path inside their filesystem (``bucket/run/...`` for S3);
    without the scheme a later reader would look for it on local disk.
    """
    if isinstance(fs, pafs.LocalFileSystem):
        return path
    return f"{_SCHEMES.get(fs.type_name, fs.type_name)}://{path.lstrip('/')}"


def write_parquet(path: str | Path, table: pa.Table) -> None:
    """Write one Parquet file atomically (any path or URI), with ctxtree's metadata."""
    parent, _, name = str(path).rstrip("/").rpartition("/")
    RunDir(parent or ".").write_table(name, table)


class RunDir:
    """One run directory: atomic JSON/Parquet files, the job binding and the cell paths."""

    def __init__(self, uri: str | Path, *, retry_s: float | None = None) -> None:
        """Args:
        retry_s: how long reads and writes wait out an unavailable store (None: the
            default, :func:`retrying`).
        """
        self.uri = str(uri).rstrip("/") or "/"
        self.fs, self.root = pafs.FileSystem.from_uri(_as_uri(self.uri))
        self.retry_s = retry_s

    def __repr__(self) -> str:
        return f"RunDir({self.uri!r})"

    def _retry(self, operation: Callable[[], Any], *, what: str) -> Any:
        return retrying(operation, what=what, seconds=self.retry_s)

    # -- paths ----------------------------------------------------------------------------
    def path(self, name: str) -> str:
        """The filesystem path of ``name`` inside the directory."""
        return f"{self.root.rstrip('/')}/{name}"

    def child(self, name: str) -> RunDir:
        """A sub-directory as a run directory of its own."""
        return RunDir(f"{self.uri}/{name}")

    def local_path(self) -> Path | None:
        """The directory on local disk, or None for object storage."""
        return Path(self.root) if isinstance(self.fs, pafs.LocalFileSystem) else None

    @property
    def location(self) -> str:
        """The directory as any process finds it: its URI on object storage, else its
        absolute local path (Tune's trials run in other working directories)."""
        return self.uri if "://" in self.uri else self.root.rstrip("/")

    def tune_storage(self) -> str:
        """Where the run's Tune experiments live: ``<run_dir>/tune`` (a path or URI)."""
        return f"{self.location}/tune"

    def exists(self, name: str) -> bool:
        info = self._retry(
            lambda: self.fs.get_file_info(self.path(name)),
            what=f"reading {name}",
        )
        return info.type != pafs.FileType.NotFound

    def entries(self) -> list[str]:
        """Names directly inside the directory (empty when it does not exist)."""
        selector = pafs.FileSelector(self.root, allow_not_found=True)
        infos = self._retry(
            lambda: self.fs.get_file_info(selector),
            what=f"listing {self.uri}",
        )
        return sorted(i.base_name for i in infos)

    # -- atomic files ---------------------------------------------------------------------
    def _atomic(self, name: str, write: Callable[[str], None]) -> None:
        self._retry(lambda: self._write_once(name, write), what=f"writing {name}")
        if os.environ.get(KILL_AFTER_WRITE_ENV) == name:
            os.kill(os.getpid(), signal.SIGKILL)

    def _write_once(self, name: str, write: Callable[[str], None]) -> None:
        """Write to a temporary name, then move it over ``name``; no temporary file stays
        behind where the store can still be reached."""
        self.fs.create_dir(self.root, recursive=True)
        tmp = self.path(f".{name}.{uuid.uuid4().hex}.tmp")
        try:
            write(tmp)
            self.fs.move(tmp, self.path(name))
        except BaseException:
            try:
                if self.fs.get_file_info(tmp).type != pafs.FileType.NotFound:
                    self.fs.delete_file(tmp)
            except OSError:
                pass  # the store is gone: readers skip temporary names
            raise

    def _read_whole(self, name: str, parse: Callable[[bytes], Any]) -> Any:
        """``name`` read in one piece and parsed. On object storage a parse that fails is
        read again: a reader racing a writer's replace can get the size of one version and
        the bytes of the next (a Parquet footer not found); a file corrupt at rest stays so.
        """

        def read() -> bytes:
            with self.fs.open_input_stream(self.path(name)) as src:
                return src.read()

        rereads = 0 if self.local_path() is not None else REREADS - 1
        for attempt in range(rereads):
            try:
                return parse(self._retry(read, what=f"reading {name}"))
            except (*CORRUPT, OSError) as err:
                if storage_unavailable(err):
                    raise
                time.sleep(0.1 * (attempt + 1))
        return parse(self._retry(read, what=f"reading {name}"))

    def write_table(self, name: str, table: pa.Table) -> None:
        """Write ``name`` (Parquet) atomically, tagged with the schema version and table."""
        meta = dict(table.schema.metadata or {})
        meta.update(
            {
                b"ctxtree.schema_version": SCHEMA_VERSION.encode(),
                b"ctxtree.table": name.removesuffix(".parquet").encode(),
            }
        )
        table = table.replace_schema_metadata(meta)
        self._atomic(name, lambda p: pq.write_table(table, p, filesystem=self.fs))

    def read_table(self, name: str) -> pa.Table:
        """A stored Parquet file.

        Raises:
            ConfigError: the file is missing, truncated, corrupt or not Parquet (its path
                named, so every command reports it as bad input).
        """
        try:
            if self.local_path() is not None:  # a rename replaces it: no torn reads
                return self._retry(lambda: self._read_local_table(name), what=f"reading {name}")
            return self._read_whole(name, lambda blob: read_parquet(pa.BufferReader(blob)))
        except (*CORRUPT, OSError) as err:
            if storage_unavailable(err):
                raise  # not the file's fault: the store is down
            raise stored_file_error(self.path(name), err) from None

    def _read_local_table(self, name: str) -> pa.Table:
        """``name`` from a local run directory, whose writes replace a file whole."""
        with self.fs.open_input_file(self.path(name)) as src:
            return read_parquet(src)

    def write_json(self, name: str, data: dict[str, Any]) -> None:
        blob = (json.dumps(data, indent=2, sort_keys=True) + "\n").encode()

        def write(p: str) -> None:
            with self.fs.open_output_stream(p) as out:
                out.write(blob)

        self._atomic(name, write)

    def read_json(self, name: str) -> dict[str, Any]:
        """A stored JSON object (errors as :meth:`read_table`)."""

        try:
            data = self._read_whole(name, lambda blob: json.loads(blob.decode()))
        except (*CORRUPT, OSError) as err:
            if storage_unavailable(err):
                raise  # not the file's fault: the store is down
            raise stored_file_error(self.path(name), err) from None
        if not isinstance(data, dict):
            raise ConfigError("stored file", self.path(name), "is not a JSON object")
        return data

    # -- the job binding ------------------------------------------------------------------
    def check_job(self, job: JobConfig) -> bool:
        """True when the directory holds a run of ``job``; False when it holds none yet.

        Raises:
            ConfigError: the directory holds a run of another job or config, or files that
                are not ctxtree's.
        """
        if not self.exists(JOB_FILE):
            foreign = [e for e in self.entries() if not _startup_file(e)]
            if foreign:
                raise ConfigError(
                    "--run-dir",
                    self.uri,
                    f"exists, is not empty and holds no ctxtree run (no {JOB_FILE}; found "
                    f"{', '.join(foreign[:3])})",
                )
            return False
        stored = self.read_json(JOB_FILE)
        if stored.get("config_hash") not in accepted_hashes(job):
            raise ConfigError("--run-dir", self.uri, _binding_mismatch(stored, job))
        return True

    def bind(self, job: JobConfig, *, start: Callable[[], None]) -> bool:
        """Resume a run of ``job`` here, or start one: ``start()`` writes its first files,
        then ``job.json`` is written, so a start killed half-way is never taken for a run.

        Returns:
            True when a run of ``job`` was resumed.
        """
        if self.check_job(job):
            return True
        for name in self.entries():  # what an interrupted start left (not the lease)
            if name == LEASE_FILE:
                continue
            self.fs.delete_file(self.path(name))
        start()
        self.write_json(PROVENANCE_FILE, environment())
        self.write_json(
            JOB_FILE,
            {
                "schema_version": SCHEMA_VERSION,
                "config_hash": settings_hash(job),
                "job": job.model_dump(mode="json", by_alias=True),
                "resolved": resolved_settings(job),
            },
        )
        return False

    def read_job(self) -> JobConfig:
        """The job this directory is bound to."""
        return JobConfig.model_validate(self.read_json(JOB_FILE)["job"])

    # -- experiment cells -----------------------------------------------------------------
    def cell(self, name: str) -> RunDir:
        """The directory of one experiment cell: ``cells/<name>``."""
        return self.child(f"{CELLS}/{name}")

    def cell_names(self) -> list[str]:
        """The cells stored so far, finished or not."""
        return self.child(CELLS).entries()

    def cell_done(self, name: str) -> bool:
        """Whether cell ``name`` has all its evaluation tables."""
        cell = self.cell(name)
        return all(cell.exists(t) for t in CELL_TABLES)


def _binding_mismatch(stored: dict[str, Any], job: JobConfig) -> str:
    """Why a stored run is not a run of ``job``: another job, or the same job resolved to
    other values (a default changed in code since the run started)."""
    name = stored.get("job", {}).get("name")
    written = job.model_dump(mode="json", by_alias=True)
    if stored.get("job") == written and "resolved" in stored:
        diff = first_difference(stored["resolved"], resolved_settings(job))
        return (
            f"holds a run of job {name!r} trained with other resolved settings ({diff}; a "
            "default changed since it started); use a new run directory"
        )
    return (
        f"holds a run of job {name!r} with config hash {stored.get('config_hash')}, not "
        f"{settings_hash(job)} (this job); use a new run directory or the same config"
    )


def _startup_file(name: str) -> bool:
    return name in STARTUP_FILES or (name.startswith(".") and name.endswith(".tmp"))


def stored_file_error(path: str, err: BaseException) -> ConfigError:
    """One line naming a stored file that cannot be read, and why."""
    first = str(err).splitlines()[0][:160] if str(err) else ""
    return ConfigError("stored file", path, f"unreadable ({type(err).__name__}: {first})")


def open_run(uri: str) -> RunDir:
    """An existing run directory whose ``job.json`` reads as a ctxtree job.

    Raises:
        ConfigError: naming ``uri`` and what is wrong (missing, not a directory, no or an
            unreadable job.json), before anything reads further.
    """
    run = RunDir(uri)
    kind = run.fs.get_file_info(run.root).type
    if kind == pafs.FileType.NotFound:
        raise ConfigError("run_dir", uri, "does not exist")
    if kind != pafs.FileType.Directory:
        raise ConfigError("run_dir", uri, "is a file, not a run directory")
    if not run.exists(JOB_FILE):
        raise ConfigError("run_dir", uri, f"holds no {JOB_FILE}: not a ctxtree run directory")
    try:
        run.read_job()
    except ConfigError:
        raise
    except (KeyError, TypeError, ValueError) as err:
        raise ConfigError(
            "run_dir", uri, f"{JOB_FILE} is not ctxtree's ({type(err).__name__})"
        ) from None
    return run
