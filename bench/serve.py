"""Serving: requests/s and p50/p99 latency of POST /act (batch 1 and 256) vs in-process act.

Trains the Figure 2 toy tree into a temporary run directory (or uses --run-dir), starts
`ctxtree serve` on a free 127.0.0.1 port, and sends a bounded number of sequential requests
from one client; the same batches then go through CompositePolicy.act in this process.

    python bench/serve.py [--requests 500] [--run-dir DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np
import yaml

from ctxtree.tree.composite import CompositePolicy

from common import write_result

JOB = Path(__file__).resolve().parents[1] / "jobs" / "demo-toy.yaml"


def _train(tmp: Path) -> Path:
    data = yaml.safe_load(JOB.read_text())
    data["training"]["env_steps"] = 6000
    job = tmp / "toy.yaml"
    job.write_text(yaml.safe_dump(data))
    run = tmp / "run"
    subprocess.run(
        [sys.executable, "-m", "ctxtree", "run", str(job), "--run-dir", str(run)],
        check=True,
        capture_output=True,
        timeout=900,
    )
    return run


def _stats(latencies: list[float]) -> dict[str, float]:
    ms = sorted(x * 1000 for x in latencies)
    return {
        "requests_per_s": round(len(ms) / (sum(ms) / 1000), 1),
        "p50_ms": round(statistics.median(ms), 3),
        "p99_ms": round(ms[min(len(ms) - 1, int(0.99 * len(ms)))], 3),
    }


def _batch(n: int, rng: np.random.Generator) -> dict[str, list]:
    obs = rng.uniform(size=(n, 3))
    ctx = np.where(rng.uniform(size=(n, 1)) < 0.5, [-5.0, 4.0], [5.0, 5.0])
    return {"obs": obs.tolist(), "context": (ctx + rng.normal(0, 0.1, (n, 2))).tolist()}


def _http(url: str, body: bytes, count: int) -> list[float]:
    out = []
    for _ in range(count):
        start = time.perf_counter()
        req = urllib.request.Request(url, data=body, method="POST")
        with urllib.request.urlopen(req, timeout=30) as resp:
            resp.read()
        out.append(time.perf_counter() - start)
    return out


def _serve(run: Path) -> tuple[subprocess.Popen, str]:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen(
        [sys.executable, "-m", "ctxtree", "serve", str(run), "--port", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    base = f"http://127.0.0.1:{port}"
    for _ in range(180):
        try:
            urllib.request.urlopen(base + "/tree", timeout=5).read()
            return proc, base
        except OSError:
            time.sleep(1)
    raise TimeoutError("server did not come up")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=500)
    parser.add_argument("--run-dir")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(args.run_dir) if args.run_dir else _train(Path(tmp))
        policy = CompositePolicy.load(run)
        proc, base = _serve(run)
        details: dict[str, dict[str, float]] = {}
        try:
            for size in (1, 256):
                payload = _batch(size, rng)
                body = json.dumps(payload).encode()
                _http(base + "/act", body, 20)  # warm-up
                details[f"http_batch_{size}"] = _stats(_http(base + "/act", body, args.requests))
                obs, ctx = np.array(payload["obs"]), np.array(payload["context"])
                local = []
                for _ in range(args.requests):
                    start = time.perf_counter()
                    policy.act(obs, ctx)
                    local.append(time.perf_counter() - start)
                details[f"in_process_batch_{size}"] = _stats(local)
        finally:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=60)
    for key, row in details.items():
        print(
            f"{key:<22} {row['requests_per_s']:>9.1f} req/s  p50 {row['p50_ms']:7.2f} ms  "
            f"p99 {row['p99_ms']:7.2f} ms"
        )
    head = details["http_batch_1"]
    path = write_result(
        name="serve",
        metric="POST /act requests/s, batch 1, one sequential client on 127.0.0.1",
        value=head["requests_per_s"],
        unit="requests/s",
        target="recorded (no target set)",
        passed=True,
        details={"requests": args.requests, **details},
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
