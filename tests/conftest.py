"""Shared fixtures: jobs built in memory, and the repository's job files."""

from __future__ import annotations

import contextlib
import json
import os
import random
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
# MLflow 3 keeps its file store (the tracking tests' backend, no server) behind this switch
os.environ.setdefault("MLFLOW_ALLOW_FILE_STORE", "true")

ROOT = Path(__file__).resolve().parents[1]
JOBS = ROOT / "jobs"
ALL_METHODS = [
    *("algo1", "base", "base-f1", "direct", "direct-f1", "oracle", "oracle-f1"),
    *("base_fair", "base_fair-f1"),
]
"""Every method a comparison with true groups reports by default, in table order."""


REFUSAL_TIMES: list[tuple[str, float]] = []
"""(case, seconds) of every refusal the suite timed; summarised at the end of the run."""


def pytest_terminal_summary(terminalreporter) -> None:
    """The suite's timing report of refusals (measured, not asserted: CI machines vary)."""
    if REFUSAL_TIMES:
        case, worst = max(REFUSAL_TIMES, key=lambda t: t[1])
        terminalreporter.write_line(
            f"refusals: {len(REFUSAL_TIMES)} timed, slowest {worst:.3f} s ({case}), "
            f"median {sorted(t for _, t in REFUSAL_TIMES)[len(REFUSAL_TIMES) // 2]:.3f} s"
        )


def ctxtree_process(*args: str, extra_env: dict[str, str] | None = None) -> subprocess.Popen:
    """The real ``ctxtree`` CLI in its own process group (so a test can kill all of it)."""
    env = {
        **os.environ,
        "OMP_NUM_THREADS": "1",
        "RAY_USAGE_STATS_ENABLED": "0",
        **(extra_env or {}),
    }
    return subprocess.Popen(
        [sys.executable, "-m", "ctxtree", *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def tree_trials(run_dir: Path) -> dict[str, Path]:
    """node id -> its trial directory in a local run's tree experiment (``tune/tree``)."""
    out = {}
    for params in (Path(run_dir) / "tune" / "tree").glob("*/params.json"):
        text = params.read_text()
        if text.strip():  # Tune may be writing it
            out[json.loads(text)["node_id"]] = params.parent
    return out


RAY_WORKER_PORTS_END = 19999
"""The last of Ray's default worker ports (10002-19999)."""


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now, between Ray's worker
    ports and the OS's ephemeral range: a port the OS picked (bind to 0) could be taken by
    a Ray component that binds port 0 before the server under test binds it (seen in CI:
    the test's HTTP request answered by a gRPC server)."""
    low, high = RAY_WORKER_PORTS_END + 1, _ephemeral_start() - 1
    for port in random.sample(range(low, high + 1), k=min(200, max(0, high - low + 1))):
        with socket.socket() as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
            return port
    with socket.socket() as s:  # no room below the ephemeral range on this machine
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ephemeral_start() -> int:
    """The first port of the OS's ephemeral range (Linux; 32768 elsewhere)."""
    try:
        return int(Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return 32768


def post_json(url: str, payload: bytes) -> tuple[int, dict]:
    """POST ``payload``; the status and the decoded JSON answer (also of an HTTP error)."""
    req = urllib.request.Request(url, data=payload, method="POST")
    try:
        with urllib.request.urlopen(req, timeout=30) as resp:
            return resp.status, json.loads(resp.read())
    except urllib.error.HTTPError as err:
        return err.code, json.loads(err.read())


@contextmanager
def serving(
    run_dir: Any, *, max_batch: int = 512, ingress: str = "auto"
) -> Iterator[tuple[str, subprocess.Popen, dict]]:
    """``ctxtree serve RUN_DIR`` on a free port: (base URL, process, its /tree answer)."""
    port = free_port()
    proc = ctxtree_process(
        "serve", str(run_dir), "--port", str(port), "--max-batch", str(max_batch),
        "--ingress", ingress,
    )  # fmt: skip
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.time() + 180
        while True:
            try:
                with urllib.request.urlopen(base + "/tree", timeout=5) as resp:
                    tree = json.loads(resp.read())
                break
            except (urllib.error.URLError, ConnectionError, TimeoutError):
                # not listening yet, or the proxy is up and the replica is still starting
                assert time.time() < deadline and proc.poll() is None, proc.stderr.read()
                time.sleep(1)
        yield base, proc, tree
    finally:
        with contextlib.suppress(ProcessLookupError):  # a test may have stopped it
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


S3_BUCKET = "ctxtree-test"


@pytest.fixture(scope="module")
def s3(tmp_path_factory) -> Iterator[str]:
    """A moto S3 server for this module, with one bucket; yields the bucket's URI.

    Reached as any S3 store is, through the standard AWS environment variables, which
    pyarrow's S3 filesystem (so Tune's storage and RLlib's checkpoints) reads.
    """
    import boto3
    from botocore.exceptions import EndpointConnectionError

    port = free_port()
    log = (tmp_path_factory.mktemp("moto") / "server.log").open("w")
    server = subprocess.Popen(
        [sys.executable, "-m", "moto.server", "-H", "127.0.0.1", "-p", str(port)],
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    env = pytest.MonkeyPatch()
    for key, value in {
        "AWS_ENDPOINT_URL": f"http://127.0.0.1:{port}",
        "AWS_ACCESS_KEY_ID": "ctxtree",
        "AWS_SECRET_ACCESS_KEY": "ctxtree",
        "AWS_DEFAULT_REGION": "us-east-1",
    }.items():
        env.setenv(key, value)
    try:
        deadline = time.time() + 60
        while True:
            try:
                boto3.client("s3").create_bucket(Bucket=S3_BUCKET)
                break
            except EndpointConnectionError:  # not listening yet
                assert time.time() < deadline and server.poll() is None, "moto did not start"
                time.sleep(0.5)
        yield f"s3://{S3_BUCKET}"
    finally:
        env.undo()
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=30)
        log.close()


def feature(name: str, kind: str = "effective", n: int = 10, **law: Any) -> dict[str, Any]:
    """A feature dict with one range covering ids 0..n-1 (constant 1.0 unless told)."""
    law = law or {"dist": "constant", "value": 1.0}
    return {"name": name, "kind": kind, "ranges": [{"ids": [0, n - 1], **law}]}


def job_dict(family: str = "pendulum", n: int = 10, features: list | None = None, **extra: Any):
    """A minimal valid job document for ``family``."""
    data: dict[str, Any] = {
        "name": "t",
        "env": {"family": family},
        "contexts": {"n": n, "seed": 0, "features": features or [feature("g", n=n)]},
    }
    data["contexts"].update(extra)
    return data


@pytest.fixture
def jobs_dir() -> Path:
    return JOBS


@pytest.fixture(scope="session")
def ray_local():
    """A plain local Ray with 2 CPUs for the whole session (what `ctxtree` starts by default)."""
    import ray

    from ctxtree.ray_session import start_ray

    start_ray()
    yield ray
    ray.shutdown()


def toy_job_data(env_steps: int = 4000) -> dict[str, Any]:
    """The demo toy as a small tree for tests of the run's mechanics: depth 1, no prune, K = 2."""
    import yaml

    data = yaml.safe_load((JOBS / "demo-toy.yaml").read_text())
    data["training"]["env_steps"] = env_steps
    data["tree"] = {"max_depth": 1, "prune": False}
    data["clustering"] = {"k": 2}
    return data


def toy_job_file(tmp_path: Path, env_steps: int = 4000) -> Path:
    """:func:`toy_job_data` written to ``tmp_path/toy.yaml``."""
    import yaml

    path = tmp_path / "toy.yaml"
    path.write_text(yaml.safe_dump(toy_job_data(env_steps)))
    return path


def wait_for(predicate: Any, timeout: float) -> None:
    """Poll ``predicate`` until it holds; TimeoutError after ``timeout`` seconds."""
    deadline = time.time() + timeout
    while not predicate():
        if time.time() > deadline:
            raise TimeoutError("condition not reached")
        time.sleep(0.3)
