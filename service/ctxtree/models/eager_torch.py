"""Torch without its compiler stack: ``torch._dynamo`` and ``torch._inductor`` (about 1.2 s of
imports) stay out of processes that never compile, a node's trial process among them.

Eager training reaches them three ways, each only to serve ``torch.compile``:

- RLlib's seeding calls ``torch.use_deterministic_algorithms(True)``, which imports
  ``torch._inductor`` to set inductor's own flag: :func:`seed_torch` sets the same torch
  flags without it (installed as RLlib's ``set_torch_seed``).
- ``torch.optim.Optimizer``'s ``add_param_group``, ``zero_grad``, ``state_dict`` and
  ``load_state_dict`` are wrapped by ``torch._disable_dynamo``, which imports ``torch._dynamo``
  on the first call to build a dynamo-disabled version of the method; eagerly that version
  is the method itself, so it is filled in as its own.
- ``torch.optim.Adam.step`` imports ``torch._dynamo`` on every call for its graph breaks:
  :class:`EagerAdam` steps under ``no_grad`` without them (what the wrapper does with
  ``differentiable=False``, the default).

:func:`keep_compiler_unloaded` installs the first two (idempotent); ``tests/test_models.py``
checks that building, training and checkpointing a policy imports neither module. A process
that does use ``torch.compile`` should not call it.
"""

from __future__ import annotations

from typing import Any

import torch

OPTIMIZER_METHODS = ("add_param_group", "zero_grad", "state_dict", "load_state_dict")


def seed_torch(seed: int | None = None) -> None:
    """RLlib's ``set_torch_seed`` on CPU, without importing ``torch._inductor``."""
    if seed is None:
        return
    torch.manual_seed(seed)
    torch._C._set_deterministic_algorithms(True, warn_only=False)
    torch.backends.cudnn.deterministic = True
    torch.backends.cudnn.benchmark = False


def keep_compiler_unloaded() -> None:
    """Install :func:`seed_torch` as RLlib's seeding and fill in the optimiser methods'
    dynamo-disabled versions (see the module's docstring)."""
    import ray.rllib.utils.debug.deterministic as rllib_seeding

    if torch.cuda.is_available():  # RLlib's own seeding also seeds CUDA and cuBLAS
        return
    rllib_seeding.set_torch_seed = seed_torch
    for name in OPTIMIZER_METHODS:
        method = getattr(torch.optim.Optimizer, name).__wrapped__
        method.__dynamo_disable = method


class EagerAdam(torch.optim.Adam):
    """torch's Adam, stepped without the graph breaks that import ``torch._dynamo``."""

    def step(self, closure: Any = None) -> Any:
        with torch.no_grad():
            return torch.optim.Adam.step.__wrapped__(self, closure)  # type: ignore[attr-defined]
