"""Starting or joining Ray the way every ctxtree entry point does.

No address (and no ``RAY_ADDRESS``): a plain local Ray with 2 CPUs, dashboard off, bound to
127.0.0.1. With an address: join that cluster (inside ``ray job submit`` Ray sets
``RAY_ADDRESS`` for the driver). Every worker gets ``OMP_NUM_THREADS=1``.
"""

from __future__ import annotations

import os

LOCAL_CPUS = 2
WORKER_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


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
    ray.init(
        num_cpus=num_cpus,
        include_dashboard=False,
        _node_ip_address="127.0.0.1",
        runtime_env=runtime_env,
        log_to_driver=False,
    )
    return "local"
