"""Serving: requests/s and p50/p99 latency of POST /act, one sequential client (batch 1 and
256) and concurrent clients from a separate process (16 clients, batch 1 and 64), against
in-process act.

Trains the Figure 2 toy tree into a temporary run directory (or uses --run-dir), starts
`ctxtree serve` on a free 127.0.0.1 port, sends a bounded number of sequential requests
from one client, then runs the load of ``--clients`` keep-alive clients for ``--seconds``
in another process (``--client`` mode of this script); the same batches then go through
CompositePolicy.act in this process. Each ingress (``--ingress direct``, the default, and
``proxy``) gets ``--repeats`` servers, interleaved. Target: the default's p99 at 16 clients,
batch 64, under 100 ms.

    python bench/serve.py [--requests 500] [--clients 16] [--seconds 10] [--repeats 2]
                          [--run-dir DIR]
    python bench/serve.py --smoke   # seconds of each, no result written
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

from common import bench_parser, write_result

INGRESSES = ("direct", "proxy")
"""``ctxtree serve --ingress``: the replica answering HTTP itself, or Ray Serve's proxy."""
JOB = Path(__file__).resolve().parents[1] / "jobs" / "demo-toy.yaml"


def _train(tmp: Path, *, env_steps: int) -> Path:
    data = yaml.safe_load(JOB.read_text())
    data["training"]["env_steps"] = env_steps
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


def _client_load(url: str, *, clients: int, batch: int, seconds: float) -> None:
    """``--client`` mode: ``clients`` threads, each with one keep-alive connection, POST the
    same batch for ``seconds``; prints the latencies as JSON (run in its own process)."""
    import http.client
    import threading
    from urllib.parse import urlparse

    where = urlparse(url)
    body = json.dumps(_batch(batch, np.random.default_rng(batch))).encode()
    latencies: list[list[float]] = [[] for _ in range(clients)]
    errors = [0] * clients
    deadline = time.perf_counter() + seconds

    def run(i: int) -> None:
        conn = http.client.HTTPConnection(where.hostname, where.port, timeout=30)
        while time.perf_counter() < deadline:
            start = time.perf_counter()
            conn.request("POST", "/act", body, {"Content-Type": "application/json"})
            resp = conn.getresponse()
            resp.read()
            if resp.status != 200:
                errors[i] += 1
            latencies[i].append(time.perf_counter() - start)
        conn.close()

    threads = [threading.Thread(target=run, args=(i,)) for i in range(clients)]
    began = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.perf_counter() - began
    flat = [x for per in latencies for x in per]
    print(json.dumps({"latencies": flat, "wall_s": wall, "errors": sum(errors)}))


def _concurrent(base: str, *, clients: int, batch: int, seconds: float) -> dict[str, float]:
    """The load of ``clients`` clients from a separate process: throughput, p50, p99."""
    out = subprocess.run(
        [
            sys.executable,
            __file__,
            "--client",
            base,
            "--clients",
            str(clients),
            "--batch",
            str(batch),
            "--seconds",
            str(seconds),
        ],
        capture_output=True,
        text=True,
        check=True,
        timeout=seconds + 120,
    )
    data = json.loads(out.stdout.strip().splitlines()[-1])
    ms = sorted(x * 1000 for x in data["latencies"])
    return {
        "clients": clients,
        "batch": batch,
        "requests": len(ms),
        "errors": data["errors"],
        "requests_per_s": round(len(ms) / data["wall_s"], 1),
        "p50_ms": round(statistics.median(ms), 3),
        "p99_ms": round(ms[min(len(ms) - 1, int(0.99 * len(ms)))], 3),
    }


def _serve(run: Path, ingress: str) -> tuple[subprocess.Popen, str]:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    command = ["serve", str(run), "--port", str(port), "--ingress", ingress]
    proc = subprocess.Popen(
        [sys.executable, "-m", "ctxtree", *command],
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


def _measure(run: Path, ingress: str, args: argparse.Namespace) -> dict[str, dict[str, float]]:
    """One server's numbers: sequential requests (batch 1 and 256) beside the same batches
    in process, then the concurrent load (batch 1 and 64)."""
    rng = np.random.default_rng(0)
    policy = CompositePolicy.load(run)
    proc, base = _serve(run, ingress)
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
        for size in (1, 64):
            details[f"concurrent_{args.clients}_batch_{size}"] = _concurrent(
                base, clients=args.clients, batch=size, seconds=args.seconds
            )
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=60)
    return details


def main() -> None:
    parser = bench_parser(__doc__)
    parser.add_argument("--requests", type=int, default=500)
    parser.add_argument("--clients", type=int, default=16)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=2, help="servers per ingress, interleaved")
    parser.add_argument("--batch", type=int, default=64, help="--client mode's batch")
    parser.add_argument("--client", metavar="URL", help="run one load process against URL")
    parser.add_argument("--run-dir")
    args = parser.parse_args()
    if args.client:
        _client_load(args.client, clients=args.clients, batch=args.batch, seconds=args.seconds)
        return
    if args.smoke:
        args.requests, args.seconds, args.clients, args.repeats = 20, 1.0, 4, 1
    runs: dict[str, list[dict[str, dict[str, float]]]] = {i: [] for i in INGRESSES}
    with tempfile.TemporaryDirectory() as tmp:
        run = (
            Path(args.run_dir)
            if args.run_dir
            else _train(Path(tmp), env_steps=1000 if args.smoke else 6000)
        )
        for _ in range(args.repeats):
            for ingress in INGRESSES:
                runs[ingress].append(_measure(run, ingress, args))
    load = f"concurrent_{args.clients}_batch_64"
    p99 = {i: statistics.median(r[load]["p99_ms"] for r in runs[i]) for i in INGRESSES}
    for ingress, repeats in runs.items():
        for key in repeats[0]:
            rows = [r[key] for r in repeats]
            print(
                f"{ingress:<7}{key:<26} "
                + "  ".join(f"p50 {r['p50_ms']:7.2f} p99 {r['p99_ms']:7.2f} ms" for r in rows)
            )
    head = p99["direct"]
    path = write_result(
        name="serve",
        metric=f"POST /act p99 latency, {args.clients} concurrent clients, batch 64 (a separate "
        "client process, 127.0.0.1), the default direct ingress (median over servers)",
        value=head,
        unit="ms",
        target="< 100 ms at 16 clients, batch 64, on 2 CPUs",
        passed=head < 100 and args.clients >= 16,
        details={
            "requests": args.requests,
            "seconds": args.seconds,
            "repeats": args.repeats,
            "p99_ms_median": p99,
            "proxy_over_direct_p99": round(p99["proxy"] / p99["direct"], 3),
            **{ingress: repeats for ingress, repeats in runs.items()},
        },
        smoke=args.smoke,
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
