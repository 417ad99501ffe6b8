"""``ctxtree serve``: the composite policy of a run over HTTP with Ray Serve.

    POST /act   {"obs": [[...], ...], "context": [[...], ...]}
                -> {"actions": [...], "leaves": ["0.1", ...]}
    GET  /tree  -> {"nodes": [...], "leaves": [...], "obs_shape": [...], "context_dim": d}

Bound to 127.0.0.1 by default. On a local Ray with one replica the replica answers HTTP
itself (Ray Serve's direct ingress: no proxy hop; 3.7x lower p99 at 16 clients in
bench/results/serve.json); on a joined cluster or with several replicas Ray Serve's proxy
is in front (``--ingress``). Bad payloads get a 4xx answer with a message, never a crash
or a 500: a body over ``max_body_bytes`` is answered 413 from its ``Content-Length`` before
it is read (a chunked body is read only up to the limit); JSON that does not parse, or nests
too deeply for the parser, 400; booleans, strings, non-finite numbers and wrong shapes 422
(as the job schema refuses them); batches over the limit 413. Every request has a timeout
(Ray Serve's ``request_timeout_s``).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ctxtree.config import ConfigError

MAX_BATCH = 4096
MAX_BODY_BYTES = 16 * 1024 * 1024
"""Default body limit: a 4096-row batch of a few dozen numbers per row fits many times."""
REQUEST_TIMEOUT_S = 30.0


@dataclass(frozen=True)
class PayloadError(Exception):
    """A request the server refuses: HTTP status and a message for the client."""

    status: int
    message: str


def _numbers_only(value: Any, depth: int) -> bool:
    """Nested lists ``depth`` deep whose leaves are JSON numbers (not booleans or strings)."""
    if depth == 0:
        return type(value) in (int, float)
    return isinstance(value, list) and all(_numbers_only(v, depth - 1) for v in value)


def _matrix(body: dict, key: str, width: tuple[int, ...], limit: int) -> np.ndarray:
    if key not in body:
        raise PayloadError(400, f"missing field {key!r}")
    value = body[key]
    if isinstance(value, list) and len(value) > limit:
        raise PayloadError(413, f"batch of {len(value)} exceeds the limit of {limit}")
    if not _numbers_only(value, 1 + len(width)):
        raise PayloadError(
            422, f"{key!r} must be a list of rows of numbers (no booleans, strings or nulls)"
        )
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise PayloadError(422, f"{key!r} must be a list of numeric rows") from None
    if arr.ndim != 1 + len(width) or tuple(arr.shape[1:]) != width:
        raise PayloadError(
            422,
            f"{key!r} must have shape [batch, {', '.join(map(str, width))}], got {list(arr.shape)}",
        )
    if len(arr) == 0:
        raise PayloadError(422, f"{key!r} is empty")
    if len(arr) > limit:
        raise PayloadError(413, f"batch of {len(arr)} exceeds the limit of {limit}")
    if not np.isfinite(arr).all():
        raise PayloadError(422, f"{key!r} contains NaN or infinite values")
    return arr.astype(np.float32)


def parse_act_payload(
    raw: bytes, *, obs_shape: tuple[int, ...], context_dim: int, max_batch: int = MAX_BATCH
) -> tuple[np.ndarray, np.ndarray]:
    """Validate a POST /act body; returns (obs, context) or raises PayloadError."""
    try:
        body = json.loads(raw, parse_constant=lambda c: math.nan)
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise PayloadError(400, "body is not valid JSON") from None
    except RecursionError:
        raise PayloadError(400, "body nests too deeply to be an act request") from None
    if not isinstance(body, dict):
        raise PayloadError(400, "body must be a JSON object with 'obs' and 'context'")
    obs = _matrix(body, "obs", obs_shape, max_batch)
    context = _matrix(body, "context", (context_dim,), max_batch)
    if len(obs) != len(context):
        raise PayloadError(422, f"{len(obs)} observations but {len(context)} contexts")
    return obs, context


def tree_summary(policy: Any) -> dict[str, Any]:
    """What GET /tree answers: the nodes (without members) and the leaves."""
    nodes = [
        {
            "node_id": n.node_id,
            "parent_id": n.parent_id,
            "depth": n.depth,
            "contexts": n.n_contexts,
            "env_steps": n.env_steps,
            "split": n.split,
            "split_reason": n.decision(),
            "final_return": n.final_return,
        }
        for n in sorted(policy.nodes.values(), key=lambda n: n.node_id)
    ]
    leaves = [n["node_id"] for n in nodes if not policy.children[n["node_id"]]]
    return {
        "nodes": nodes,
        "leaves": leaves,
        "obs_shape": list(policy.obs_shape),
        "context_dim": policy.context_dim,
    }


async def read_body(request: Any, limit: int) -> bytes:
    """The request body, refused (413) from ``Content-Length`` before it is read, or as soon
    as a body without one (chunked) grows past ``limit``."""
    declared = request.headers.get("content-length")
    if declared is not None:
        try:
            size = int(declared)
        except ValueError:
            raise PayloadError(400, f"Content-Length {declared!r} is not a number") from None
        if size > limit:
            raise PayloadError(413, f"body of {size} bytes exceeds the limit of {limit}")
    chunks, total = [], 0
    async for chunk in request.stream():
        total += len(chunk)
        if total > limit:
            raise PayloadError(413, f"body exceeds the limit of {limit} bytes")
        chunks.append(chunk)
    return b"".join(chunks)


async def respond(request: Any, *, server: Any, max_batch: int, max_body_bytes: int) -> Any:
    """One request's answer: the tree (GET /tree), actions (POST /act), or a 4xx error.

    Args:
        server: the deployment (its ``policy``, ``summary`` and batched ``act``).
    """
    from starlette.responses import JSONResponse

    path = request.url.path.rstrip("/")
    if request.method == "GET" and path.endswith("/tree"):
        return JSONResponse(server.summary)
    if not path.endswith("/act"):
        return JSONResponse({"error": f"no route {request.method} {path}"}, 404)
    if request.method != "POST":
        return JSONResponse({"error": "use POST /act"}, 405)
    try:
        obs, context = parse_act_payload(
            await read_body(request, max_body_bytes),
            obs_shape=server.policy.obs_shape,
            context_dim=server.policy.context_dim,
            max_batch=max_batch,
        )
    except PayloadError as err:
        return JSONResponse({"error": err.message}, err.status)
    actions, leaves = await server.act((obs, context))
    return JSONResponse({"actions": actions, "leaves": leaves})


def act_together(policy: Any, requests: list[tuple[np.ndarray, np.ndarray]]) -> list[tuple]:
    """Requests that arrive together act as one batch (one routing, one forward per leaf),
    then each gets its own rows of actions and leaves back."""
    result = policy.act_with_leaves(
        np.concatenate([o for o, _ in requests]), np.concatenate([c for _, c in requests])
    )
    actions, leaves = result.actions.tolist(), [str(x) for x in result.leaves]
    out, start = [], 0
    for obs, _ in requests:
        end = start + len(obs)
        out.append((actions[start:end], leaves[start:end]))
        start = end
    return out


def build_app(
    run_dir: str,
    *,
    max_batch: int = MAX_BATCH,
    max_body_bytes: int = MAX_BODY_BYTES,
    replicas: int = 1,
) -> Any:
    """The Ray Serve application serving ``run_dir``'s composite policy."""
    from ray import serve
    from starlette.requests import Request
    from starlette.responses import JSONResponse

    @serve.deployment(ray_actor_options={"num_cpus": 0}, max_ongoing_requests=64)
    class CompositeServer:
        def __init__(self) -> None:
            from ctxtree.tree.composite import CompositePolicy

            self.policy = CompositePolicy.load(run_dir)
            for leaf in tree_summary(self.policy)["leaves"]:
                self.policy.policy(leaf)  # load every leaf before the first request
            self.summary = tree_summary(self.policy)

        async def __call__(self, request: Request) -> JSONResponse:
            limits = {"max_batch": max_batch, "max_body_bytes": max_body_bytes}
            return await respond(request, server=self, **limits)

        @serve.batch(max_batch_size=32, batch_wait_timeout_s=0.001)
        async def act(self, requests: list[tuple[np.ndarray, np.ndarray]]) -> list[tuple]:
            return act_together(self.policy, requests)

    deployment = CompositeServer.options(num_replicas=replicas)  # type: ignore[attr-defined]
    return deployment.bind()


@dataclass(frozen=True)
class ServeOptions:
    """How ``ctxtree serve`` serves a run."""

    host: str = "127.0.0.1"
    port: int = 8000
    address: str | None = None
    max_batch: int = MAX_BATCH
    max_body_bytes: int = MAX_BODY_BYTES
    request_timeout_s: float = REQUEST_TIMEOUT_S
    replicas: int = 1
    """Server processes; one measured as well as two on 2 CPUs (bench/serve.py)."""
    ingress: Literal["direct", "proxy"] = "direct"
    """direct: the replica answers HTTP on ``port`` itself (Ray Serve's direct ingress, no
    proxy hop; bench/serve.py measures both), for a local Ray this command starts and one
    replica; proxy: Ray Serve's HTTP proxy in front of the replicas (a joined cluster, or
    several replicas)."""


def direct_ingress_env(port: int) -> dict[str, str]:
    """The environment under which Ray Serve's one ingress replica listens on ``port``
    itself (read by Serve's controller and replica processes when they start)."""
    return {
        "RAY_SERVE_ENABLE_DIRECT_INGRESS": "1",
        "RAY_SERVE_DIRECT_INGRESS_MIN_HTTP_PORT": str(port),
        "RAY_SERVE_DIRECT_INGRESS_MAX_HTTP_PORT": str(port + 1),
    }


def joins_cluster(address: str | None) -> bool:
    """Whether serving joins a running Ray cluster (``--address`` or ``RAY_ADDRESS``)
    rather than starting a local Ray."""
    return bool(address or os.environ.get("RAY_ADDRESS"))


def choose_ingress(requested: str, *, joined: bool, replicas: int) -> Literal["direct", "proxy"]:
    """``--ingress``: "auto" is direct where it can be (a local Ray, one replica), else the
    proxy; "direct" where it cannot be is refused before Ray starts."""
    if requested == "proxy" or (requested == "auto" and (joined or replicas > 1)):
        return "proxy"
    if joined or replicas > 1:
        why = "a joined Ray cluster" if joined else f"{replicas} replicas"
        raise ConfigError(
            "--ingress", requested, f"needs a local Ray and one replica, not {why}: use proxy"
        )
    return "direct"


def check_port_free(host: str, port: int) -> None:
    """Refuse a port this machine cannot listen on before Ray starts (Serve would retry
    for a minute and then fail the deployment)."""
    import socket

    with socket.socket() as sock:
        try:
            sock.bind((host, port))
        except OSError as err:
            raise ConfigError("--port", port, f"cannot listen on {host}: {err.strerror}") from None


def free_port(host: str) -> int:
    """A port nothing listens on at ``host`` now (the OS's pick)."""
    import socket

    with socket.socket() as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])


def serve_forever(run_dir: str, options: ServeOptions) -> None:
    """Start Ray (or join ``options.address``), deploy the server, block until SIGINT or
    SIGTERM, then stop: the local Ray this started goes down with it (seconds, no Serve
    shutdown handshake); on a joined cluster only this application is deleted."""
    import signal
    import sys
    import threading

    import ray
    from ray import serve

    from ctxtree.ray_session import start_ray

    stop = threading.Event()

    def arm() -> None:  # before Ray starts (a signal then waits for the deploy), and after
        for sig in (signal.SIGINT, signal.SIGTERM):  # ray.init, which replaces SIGTERM's
            signal.signal(sig, lambda *_: stop.set())

    arm()
    joining = joins_cluster(options.address)
    direct = choose_ingress(options.ingress, joined=joining, replicas=options.replicas) == "direct"
    if direct:  # before Ray starts: its processes inherit this environment
        os.environ.update(direct_ingress_env(options.port))
    joined = start_ray(options.address) != "local"
    arm()
    serve.start(
        http_options={
            "host": options.host,
            "port": free_port(options.host) if direct else options.port,  # the unused proxy's
            "request_timeout_s": options.request_timeout_s,
        }
    )
    app = build_app(
        run_dir,
        max_batch=options.max_batch,
        max_body_bytes=options.max_body_bytes,
        replicas=options.replicas,
    )
    serve.run(app, name="ctxtree", route_prefix="/")
    print(
        f"serving {run_dir} at http://{options.host}:{options.port} (POST /act, GET /tree)",
        flush=True,
    )
    stop.wait()
    print("shutting down", file=sys.stderr, flush=True)
    if joined:
        serve.delete("ctxtree")
    ray.shutdown()
