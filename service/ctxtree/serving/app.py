"""``ctxtree serve``: the composite policy of a run over HTTP with Ray Serve.

    POST /act   {"obs": [[...], ...], "context": [[...], ...]}
                -> {"actions": [...], "leaves": ["0.1", ...]}
    GET  /tree  -> {"nodes": [...], "leaves": [...], "obs_shape": [...], "context_dim": d}

Bound to 127.0.0.1 by default. Bad payloads (not JSON, missing fields, wrong shapes,
non-finite numbers, batches over the limit) get a 4xx answer with a message, never a crash.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

MAX_BATCH = 4096


@dataclass(frozen=True)
class PayloadError(Exception):
    """A request the server refuses: HTTP status and a message for the client."""

    status: int
    message: str


def _matrix(body: dict, key: str, width: tuple[int, ...], limit: int) -> np.ndarray:
    if key not in body:
        raise PayloadError(400, f"missing field {key!r}")
    try:
        arr = np.asarray(body[key], dtype=np.float64)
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
            "split_reason": n.split_reason,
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


def build_app(run_dir: str, *, max_batch: int = MAX_BATCH) -> Any:
    """The Ray Serve application serving ``run_dir``'s composite policy."""
    from ray import serve
    from starlette.requests import Request
    from starlette.responses import JSONResponse

    @serve.deployment(ray_actor_options={"num_cpus": 0})
    class CompositeServer:
        def __init__(self) -> None:
            from ctxtree.tree.composite import CompositePolicy

            self.policy = CompositePolicy.load(run_dir)
            for leaf in tree_summary(self.policy)["leaves"]:
                self.policy.policy(leaf)  # load every leaf before the first request
            self.summary = tree_summary(self.policy)

        async def __call__(self, request: Request) -> JSONResponse:
            path = request.url.path.rstrip("/")
            if request.method == "GET" and path.endswith("/tree"):
                return JSONResponse(self.summary)
            if not path.endswith("/act"):
                return JSONResponse({"error": f"no route {request.method} {path}"}, 404)
            if request.method != "POST":
                return JSONResponse({"error": "use POST /act"}, 405)
            try:
                obs, context = parse_act_payload(
                    await request.body(),
                    obs_shape=self.policy.obs_shape,
                    context_dim=self.policy.context_dim,
                    max_batch=max_batch,
                )
            except PayloadError as err:
                return JSONResponse({"error": err.message}, err.status)
            result = self.policy.act_with_leaves(obs, context)
            return JSONResponse(
                {"actions": result.actions.tolist(), "leaves": [str(x) for x in result.leaves]}
            )

    return CompositeServer.bind()  # type: ignore[attr-defined]  # added by @serve.deployment


def serve_forever(
    run_dir: str, *, host: str, port: int, address: str | None, max_batch: int = MAX_BATCH
) -> None:
    """Start Ray (or join ``address``), deploy the server and block until interrupted."""
    import signal
    import sys
    import threading

    from ray import serve

    from ctxtree.ray_session import start_ray

    start_ray(address)
    serve.start(http_options={"host": host, "port": port})
    serve.run(build_app(run_dir, max_batch=max_batch), name="ctxtree", route_prefix="/")
    print(f"serving {run_dir} at http://{host}:{port} (POST /act, GET /tree)", flush=True)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    stop.wait()
    print("shutting down", file=sys.stderr, flush=True)
    serve.shutdown()
