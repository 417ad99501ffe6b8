"""Reading a run's Parquet files starts no Arrow worker thread (none can abort the exit)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pyarrow as pa
import pytest

from ctxtree.parquet_reads import read_parquet
from ctxtree.run_dir import RunDir

# A fresh interpreter: the test process's own earlier reads may have started Arrow's pools.
COUNT_THREADS = textwrap.dedent(
    """
    import os, sys
    import pyarrow as pa
    from ctxtree.run_dir import RunDir

    def threads():
        return len(os.listdir("/proc/self/task"))

    run = RunDir(sys.argv[1])
    run.write_table("t.parquet", pa.table({"a": list(range(1000)), "b": [1.5] * 1000}))
    before = threads()
    for _ in range(3):
        assert run.read_table("t.parquet").num_rows == 1000
    EXTRA
    print(before, threads())
    """
)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="counts /proc/self/task")
@pytest.mark.parametrize("uri", [False, True], ids=["path", "file-uri"])
def test_reading_a_run_dir_starts_no_arrow_threads(tmp_path, uri):
    """Arrow's thread pools alive at exit can abort a finished command (SIGABRT): a
    ``pq.read_table`` starts 1-3 workers on its first call; ctxtree's reads start none."""
    root = f"file://{tmp_path}" if uri else str(tmp_path)
    script = COUNT_THREADS.replace("EXTRA", "")
    out = subprocess.run(
        [sys.executable, "-c", script, root], capture_output=True, text=True, check=True
    ).stdout.split()
    before, after = int(out[0]), int(out[1])
    assert after == before, f"{after - before} thread(s) started by reading Parquet"


def test_the_check_can_fail(tmp_path):
    """The same count sees the threads that pyarrow's own ``read_table`` starts."""
    extra = "import pyarrow.parquet as pq; pq.read_table(run.path('t.parquet'))"
    out = subprocess.run(
        [sys.executable, "-c", COUNT_THREADS.replace("EXTRA", extra), str(tmp_path)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    assert int(out[1]) > int(out[0])


def test_reads_what_was_written_with_its_metadata(tmp_path):
    """The thread-free read returns the table and the schema metadata ctxtree tags it with."""
    run = RunDir(str(tmp_path))
    table = pa.table({"x": [1, 2, 3], "y": ["a", "b", "c"]})
    run.write_table("x.parquet", table)
    back = run.read_table("x.parquet")
    assert back.select(["x", "y"]).equals(table)
    assert back.schema.metadata[b"ctxtree.table"] == b"x"
    assert read_parquet(tmp_path / "x.parquet").equals(back)
