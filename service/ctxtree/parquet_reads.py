"""Reading Parquet without Arrow's thread pools, so that no Arrow worker outlives a command.

Arrow's CPU and IO thread pools start on a process's first threaded read and are torn down
at interpreter exit; a worker still alive then aborts the process (SIGABRT, "terminate called
without an active exception": apache/arrow#34314), the likely cause of the SIGABRT a
finished ``ctxtree status --watch`` gave once in CI. ctxtree's tables are small or read
once, so a read on the calling thread costs nothing that matters: ``pq.read_table`` starts
1-3 worker threads on its first call, this starts none (measured with pyarrow 26 on a 2-CPU
machine).
"""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq


def read_parquet(source: str | Path | pa.NativeFile) -> pa.Table:
    """The whole Parquet file at ``source`` (a local path or an open Arrow file), read on
    this thread: no pre-buffering (Arrow's IO pool) and no threaded decoding (its CPU pool).
    """
    return pq.ParquetFile(source, pre_buffer=False).read(use_threads=False)
