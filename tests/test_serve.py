"""The composite policy: routing, batched acting, and `ctxtree serve` over real HTTP."""

from __future__ import annotations

import contextlib
import json
import shutil
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from ctxtree.cli import main
from ctxtree.serving.app import PayloadError, parse_act_payload
from ctxtree.tree.composite import CompositePolicy
from ctxtree.tree.store import TreeStore

from conftest import JOBS, post_json, serving


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("served")
    data = yaml.safe_load((JOBS / "demo-toy.yaml").read_text())
    data["training"]["env_steps"] = 6000
    job = tmp / "toy.yaml"
    job.write_text(yaml.safe_dump(data))
    out = tmp / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "ctxtree", "run", str(job), "--run-dir", str(out)],
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


def test_training_contexts_reach_the_leaf_that_holds_them(run_dir):
    policy = CompositePolicy.load(run_dir)
    state = TreeStore(str(run_dir)).read_tree()
    contexts = TreeStore(str(run_dir)).read_contexts()
    row = {int(c): i for i, c in enumerate(contexts.ids)}
    for leaf in state.leaves():
        routed = policy.route(contexts.observed[[row[c] for c in leaf.members]])
        assert set(routed) == {leaf.node_id}


def test_unseen_contexts_near_a_cluster_reach_it(run_dir):
    policy = CompositePolicy.load(run_dir)
    state = TreeStore(str(run_dir)).read_tree()
    contexts = TreeStore(str(run_dir)).read_contexts()
    for leaf in state.leaves():
        members = contexts.subset(leaf.members).observed
        centre = members.mean(axis=0) + np.array([0.2, 0.01], dtype=np.float32)
        assert policy.route(centre[None])[0] == leaf.node_id
    # a context never seen: c1 = 0 (between the groups) with c2 = 4 goes to the c2 = 4 leaf
    low = next(n for n in state.leaves() if contexts.subset(n.members).params["c2"][0] < 4.5)
    assert policy.route(np.array([[0.0, 4.0]], np.float32))[0] == low.node_id


def test_act_uses_each_rows_leaf_policy(run_dir):
    policy = CompositePolicy.load(run_dir)
    contexts = TreeStore(str(run_dir)).read_contexts()
    obs = np.random.default_rng(0).uniform(size=(8, 3)).astype(np.float32)
    ctx = contexts.observed[[0, 1, 10, 11, 20, 21, 30, 31]]
    result = policy.act_with_leaves(obs, ctx)
    for i, leaf in enumerate(result.leaves):
        alone = policy.policy(leaf).act(obs[i : i + 1], ctx[i : i + 1])
        assert result.actions[i] == alone[0]


@pytest.mark.parametrize(
    ("body", "status", "needle"),
    [
        (b"not json", 400, "JSON"),
        (b"[1, 2]", 400, "object"),
        (b'{"context": [[1, 2]]}', 400, "missing field 'obs'"),
        (b'{"obs": [[1, 2]], "context": [[1, 2]]}', 422, "shape"),
        (b'{"obs": [[1, 2, NaN]], "context": [[1, 2]]}', 422, "NaN"),
        (b'{"obs": [[1, 2, 3]], "context": [[1, 2], [3, 4]]}', 422, "1 observations but 2"),
        (b'{"obs": [["a", 2, 3]], "context": [[1, 2]]}', 422, "numbers"),
        (b'{"obs": [[true, true, true]], "context": [[1, 2]]}', 422, "no booleans"),
        (b'{"obs": [[1, 2, 3]], "context": [[1, null]]}', 422, "numbers"),
        (b'{"obs": ' + b"[" * 100_000 + b"]" * 100_000 + b', "context": [[1, 2]]}', 400, "nests"),
        (json.dumps({"obs": [[0, 0, 0]] * 9, "context": [[0, 0]] * 9}).encode(), 413, "limit"),
    ],
)
def test_bad_payloads_are_refused(body, status, needle):
    with pytest.raises(PayloadError) as err:
        parse_act_payload(body, obs_shape=(3,), context_dim=2, max_batch=8)
    assert err.value.status == status and needle in err.value.message


@pytest.mark.parametrize("ingress", ["auto", "proxy"])
def test_http_endpoint_matches_the_python_api(run_dir, ingress):
    """The same answers and refusals with the replica answering HTTP itself (auto: direct
    on this local Ray) and behind Ray Serve's proxy."""
    with serving(run_dir, max_batch=512, ingress=ingress) as (base, proc, tree):
        stored = TreeStore(str(run_dir)).read_tree()
        assert tree["leaves"] == sorted(n.node_id for n in stored.leaves())
        assert tree["context_dim"] == 2 and tree["obs_shape"] == [3]
        policy = CompositePolicy.load(run_dir)
        rng = np.random.default_rng(1)
        obs = rng.uniform(size=(64, 3)).astype(np.float32)
        ctx = np.concatenate([rng.normal([-5, 4], 0.2, (32, 2)), rng.normal([5, 5], 0.2, (32, 2))])
        ctx = ctx.astype(np.float32)
        status, answer = post_json(
            base + "/act", json.dumps({"obs": obs.tolist(), "context": ctx.tolist()}).encode()
        )
        assert status == 200
        expected = policy.act_with_leaves(obs, ctx)
        assert answer["actions"] == expected.actions.tolist()
        assert answer["leaves"] == [str(x) for x in expected.leaves]
        for body, code in [
            (b"{", 400),
            (b'{"obs": [[1, 2]], "context": [[1, 2]]}', 422),
            (json.dumps({"obs": [[0, 0, 0]] * 600, "context": [[0, 0]] * 600}).encode(), 413),
        ]:
            assert post_json(base + "/act", body)[0] == code
        one = json.dumps({"obs": [[0.5, 0.5, 0.0]], "context": [[-5.0, 4.0]]}).encode()
        answered = sum(post_json(base + "/act", one)[0] == 200 for _ in range(1000))
        assert answered == 1000
        assert proc.poll() is None  # still serving after the bad payloads and the load
        port = int(base.rsplit(":", 1)[1])
        took, status = _oversized(port, declared=200 * 1024 * 1024)
        assert status == 413 and took < 1.0, (status, took)  # refused before it is read
        took, status = _oversized(port, declared=None)  # chunked, no Content-Length
        assert status == 413 and took < 5.0, (status, took)
        assert post_json(base + "/act", one)[0] == 200  # still serving


def _oversized(port: int, *, declared: int | None) -> tuple[float, int]:
    """POST /act with a body of ``declared`` bytes (only its first MiB sent), or a chunked
    body of 32 MiB; seconds to the answer and its status."""
    start = time.time()
    with socket.create_connection(("127.0.0.1", port), timeout=30) as sock:
        if declared is not None:
            head = f"POST /act HTTP/1.1\r\nHost: x\r\nContent-Length: {declared}\r\n\r\n"
            sock.sendall(head.encode() + b"[" * 1024 * 1024)
        else:
            head = "POST /act HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n"
            sock.sendall(head.encode())
            chunk = b"[" * 1024 * 1024
            with contextlib.suppress(OSError):  # the server may close once it has refused
                for _ in range(32):
                    sock.sendall(b"%x\r\n%s\r\n" % (len(chunk), chunk))
                sock.sendall(b"0\r\n\r\n")
        answer = sock.recv(4096).decode(errors="replace")
    return time.time() - start, int(answer.split()[1])


def test_ctrl_c_stops_the_server_within_10_s_without_error_lines(run_dir):
    """Ctrl-C ends the server cleanly and soon. Most of the wait is the local Ray's own
    shutdown (Serve's controller, proxy and replicas, the raylet): under 5 s on the earlier
    2-CPU machines, 5.97 s once on a slower AMD EPYC; the bound is a hang check, not a
    benchmark."""
    with serving(run_dir) as (_, proc, _):
        start = time.time()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        took = time.time() - start
    assert proc.returncode == 0 and took < 10.0, (took, err[-2000:])
    assert not [line for line in err.splitlines() if "rror" in line], err[-2000:]


def test_serve_options_that_cannot_be_met_are_refused_before_ray_starts(run_dir, capsys):
    assert main(["serve", str(run_dir), "--ingress", "direct", "--replicas", "2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--ingress = 'direct'" in err and "2 replicas" in err, err
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["serve", str(run_dir), "--port", str(port)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"--port = {port}: cannot listen on 127.0.0.1" in err, err


def test_a_copied_run_serves_from_the_copy_and_a_deleted_checkpoint_is_refused(
    run_dir, tmp_path, capsys
):
    copy = tmp_path / "moved"
    shutil.copytree(run_dir, copy)
    state = TreeStore(str(copy)).read_tree()
    leaf = state.leaves()[0]
    assert leaf.checkpoint.startswith(str(copy.resolve()))  # the copy's own checkpoints
    CompositePolicy.load(copy)
    shutil.rmtree(leaf.checkpoint)
    assert main(["serve", str(copy), "--port", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and leaf.checkpoint in err and "does not exist" in err
