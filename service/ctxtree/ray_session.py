"""Starting or joining Ray the way every ctxtree entry point does.

No address (and no ``RAY_ADDRESS``): a plain local Ray with 2 CPUs, dashboard off, bound to
127.0.0.1. With an address: join that cluster (inside ``ray job submit`` Ray sets
``RAY_ADDRESS`` for the driver). Every worker gets ``OMP_NUM_THREADS=1``.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

from ctxtree.interrupts import rearm

LOCAL_CPUS = 2
WORKER_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@contextlib.contextmanager
def _loopback_only() -> Iterator[None]:
    """Make a local Ray use 127.0.0.1 as its node IP, so every Ray server binds loopback only.

    ``ray.init(_node_ip_address="127.0.0.1")`` does not do it: Ray resolves a loopback
    address to the machine's routable IP, and Ray 2.61's servers bind to the node IP. Ray
    uses the loopback IP itself where it does not support clusters (its
    ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER`` switch); this turns that switch off while the local
    Ray starts, in this process only (Ray's own processes get the node IP as an argument), so
    neither child processes (a ``ray start`` of a real cluster) nor a later ``ray.init`` that
    joins a cluster are affected.
    """
    from ray._private import ray_constants

    before = ray_constants.ENABLE_RAY_CLUSTER
    ray_constants.ENABLE_RAY_CLUSTER = False
    try:
        yield
    finally:
        ray_constants.ENABLE_RAY_CLUSTER = before


def start_ray(address: str | None = None, *, num_cpus: int = LOCAL_CPUS) -> str:
    """Initialise Ray (idempotent); returns "local" or the address joined."""
    import ray

    if ray.is_initialized():
        return "existing"
    address = address or os.environ.get("RAY_ADDRESS")
    runtime_env = {"env_vars": WORKER_ENV}
    if address:
        ray.init(address=address, runtime_env=runtime_env, log_to_driver=False)
        rearm()  # ray.init replaced the SIGTERM handler
        return address
    with _loopback_only():
        ray.init(
            # "local": a new Ray even when a `ray start` cluster runs on this machine (a bare
            # ray.init() would join it, and refuse num_cpus)
            address="local",
            num_cpus=num_cpus,
            include_dashboard=False,
            runtime_env=runtime_env,
            log_to_driver=False,
        )
    rearm()  # ray.init replaced the SIGTERM handler
    return "local"


def on_this_node(fn, *, num_cpus: int = 1):
    """``fn`` as a Ray task pinned to the driver's node (which reads the run's checkpoints)."""
    import ray
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    here = NodeAffinitySchedulingStrategy(ray.get_runtime_context().get_node_id(), soft=False)
    return ray.remote(num_cpus=num_cpus)(fn).options(scheduling_strategy=here)
