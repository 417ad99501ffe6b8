"""Starting or joining Ray the way every ctxtree entry point does.

No address (and no ``RAY_ADDRESS``): a plain local Ray with 2 CPUs, dashboard off, bound to
127.0.0.1. With an address: join that cluster (inside ``ray job submit`` Ray sets
``RAY_ADDRESS`` for the driver). Every worker gets ``OMP_NUM_THREADS=1``.
"""

from __future__ import annotations

import os

LOCAL_CPUS = 2
WORKER_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _loopback_only() -> None:
    """Make a local Ray use 127.0.0.1 as its node IP, so every Ray server binds loopback only.

    ``ray.init(_node_ip_address="127.0.0.1")`` does not do it: Ray resolves a loopback
    address to the machine's routable IP, and Ray 2.61's servers bind to the node IP. Ray
    uses the loopback IP itself where it does not support clusters (its
    ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER`` switch); this turns that switch off for this process
    (the constant is read at import) and for the processes it starts. Local only: a driver
    joining a cluster keeps its routable IP.
    """
    from ray._private import ray_constants

    os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
    ray_constants.ENABLE_RAY_CLUSTER = False


def start_ray(address: str | None = None, *, num_cpus: int = LOCAL_CPUS) -> str:
    """Initialise Ray (idempotent); returns "local" or the address joined."""
    import ray

    if ray.is_initialized():
        return "existing"
    address = address or os.environ.get("RAY_ADDRESS")
    runtime_env = {"env_vars": WORKER_ENV}
    if address:
        ray.init(address=address, runtime_env=runtime_env, log_to_driver=False)
        return address
    _loopback_only()
    ray.init(
        num_cpus=num_cpus,
        include_dashboard=False,
        runtime_env=runtime_env,
        log_to_driver=False,
    )
    return "local"
