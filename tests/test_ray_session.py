"""The local Ray that every ctxtree command starts listens on loopback only."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent(
    """
    import json, os, socket, struct
    from ctxtree.ray_session import start_ray
    start_ray()
    import ray

    @ray.remote
    def ping():
        return 1

    assert ray.get(ping.remote()) == 1

    def tree(pid):
        kids = open(f"/proc/{pid}/task/{pid}/children").read().split()
        return {pid}.union(*[tree(int(k)) for k in kids])

    inodes = set()
    for pid in tree(os.getpid()):
        try:
            fds = os.listdir(f"/proc/{pid}/fd")
        except OSError:
            continue
        for fd in fds:
            try:
                link = os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue
            if link.startswith("socket:["):
                inodes.add(link[8:-1])

    def addr(hexaddr):
        raw = bytes.fromhex(hexaddr)
        if len(raw) == 4:
            return socket.inet_ntop(socket.AF_INET, raw[::-1])
        words = b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4))
        return socket.inet_ntop(socket.AF_INET6, words)

    listening = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in open(table).read().splitlines()[1:]:
            f = line.split()
            if f[3] == "0A" and f[9] in inodes:
                listening.append(addr(f[1].split(":")[0]))
    print(json.dumps({"node_ip": ray.nodes()[0]["NodeManagerAddress"], "listening": listening}))
    ray.shutdown()
    """
)


def test_local_ray_servers_bind_loopback_only():
    env = {**os.environ, "OMP_NUM_THREADS": "1", "RAY_USAGE_STATS_ENABLED": "0"}
    env.pop("RAY_ADDRESS", None)
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=180
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    seen = json.loads(proc.stdout.strip().splitlines()[-1])
    assert seen["node_ip"] == "127.0.0.1"
    assert len(seen["listening"]) >= 3  # GCS, raylet, workers...
    assert all(a in ("127.0.0.1", "::ffff:127.0.0.1", "::1") for a in seen["listening"]), seen
