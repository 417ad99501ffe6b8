"""What every config section shares: one strict base class, and errors that name the field.

A job file is read by :mod:`ctxtree.config.loader` (safe YAML, no duplicate keys or aliases);
nothing in it is imported or evaluated. Every
section forbids unknown keys and non-finite numbers. Checks that need more than one section
run in :mod:`ctxtree.config.checks` and :func:`ctxtree.envs.contexts.check_contexts`, so that
a bad job is refused before anything trains.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

MAX_SEED = 2**32 - 1
"""Seeds are what numpy's SeedSequence and RLlib accept: 0 .. 2**32 - 1."""
MAX_CONTEXTS = 1_000_000
"""Largest N: 1M contexts are about 100 MB of Parquet and what the tree is benchmarked at."""
MAX_ENV_STEPS = 1_000_000_000
"""Largest budget of one policy (about a day of one CPU at ctxtree's speed)."""
MAX_DEPTH = 8
MAX_K = 64
MAX_WIDTH = 4096
"""Widest hidden layer and largest embedding."""
MAX_BATCH = 1_000_000
"""Largest batch, minibatch or episode count."""

Seed = Annotated[int, Field(ge=0, le=MAX_SEED)]
Steps = Annotated[int, Field(ge=1, le=MAX_ENV_STEPS)]
Count = Annotated[int, Field(ge=1, le=MAX_BATCH)]


class ConfigError(ValueError):
    """A job config value that cannot be used; names the field path and the offending value."""

    def __init__(self, path: str, value: Any, message: str) -> None:
        self.path = path
        self.value = value
        self.message = message
        shown = repr(value)
        shown = shown if len(shown) <= 240 else f"{shown[:60]}... ({len(shown)} characters)"
        super().__init__(f"{path} = {shown}: {message}")


class StrictSection(BaseModel):
    """Base of every config section: frozen, strict types (no "40" for 40, no true for 1),
    unknown keys and NaN/inf refused."""

    model_config = ConfigDict(
        extra="forbid",
        frozen=True,
        allow_inf_nan=False,
        populate_by_name=True,
        strict=True,
        use_attribute_docstrings=True,  # field docstrings are the descriptions (docs/jobs.md)
    )


def _format_loc(loc: tuple[Any, ...]) -> str:
    """Turn a pydantic error location into ``a.b[2].c``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif str(part).startswith(("function-", "tagged-union")):
            continue
        else:
            out += f".{part}" if out else str(part)
    return out or "<root>"


def first_error(err: ValidationError) -> ConfigError:
    """The first pydantic error as a ConfigError naming the field path and its input."""
    e = err.errors(include_url=False)[0]
    msg = e["msg"].removeprefix("Value error, ")
    return ConfigError(_format_loc(e["loc"]), e.get("input"), msg)


def reject_non_finite(node: Any, path: str) -> None:
    """Refuse NaN/inf anywhere (also in free-form maps the schemas cannot see into)."""
    if isinstance(node, float) and not math.isfinite(node):
        raise ConfigError(path or "<root>", node, "must be a finite number")
    if isinstance(node, dict):
        for key, value in node.items():
            reject_non_finite(value, f"{path}.{key}" if path else str(key))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            reject_non_finite(value, f"{path}[{i}]")
