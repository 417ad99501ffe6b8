"""Loading a job: bounded, strict YAML -> schemas -> cross-field checks, or a ConfigError.

The file is read up to :data:`MAX_JOB_BYTES`, decoded as strict UTF-8 and parsed by
:class:`JobLoader`: YAML's safe loader that also refuses duplicate keys (a second
``training:`` would silently replace the first) and anchors/aliases (a few hundred bytes of
nested aliases expand to gigabytes). Nothing in a job is imported or evaluated.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import ValidationError

from ctxtree.config import ConfigError, JobConfig, first_error, reject_non_finite
from ctxtree.config.checks import check_budget, check_experiment, check_tracking
from ctxtree.config.loader import MAX_JOB_BYTES, parse_yaml
from ctxtree.envs.contexts import check_contexts


def parse_job(data: Any) -> JobConfig:
    """Validate an already-loaded YAML document into a JobConfig and run the cross-field checks.

    Raises:
        ConfigError: on the first problem found, naming its field path and value.
    """
    if not isinstance(data, dict):
        raise ConfigError("<root>", type(data).__name__, "a job file must be a YAML mapping")
    reject_non_finite(data, "")
    try:
        job = JobConfig.model_validate(data)
    except ValidationError as err:
        raise first_error(err) from None
    check_contexts(job)
    check_budget(job)
    check_experiment(job)
    check_tracking(job)
    return job


def apply_overrides(data: Any, overrides: list[str]) -> Any:
    """Set ``a.b.c=VALUE`` items (VALUE read as YAML) in a loaded job document.

    Raises:
        ConfigError: for an item that is not KEY=VALUE or a path through a non-mapping.
    """
    for item in overrides:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise ConfigError("--set", item, "expected KEY=VALUE, e.g. training.env_steps=5000")
        node = data
        parts = key.split(".")
        for i, part in enumerate(parts[:-1]):
            node = node.setdefault(part, {}) if isinstance(node, dict) else None
            if not isinstance(node, dict):
                raise ConfigError(".".join(parts[: i + 1]), node, "is not a mapping")
        node[parts[-1]] = parse_yaml(text, path=key, value=text)
    return data


def _read_text(path: Path) -> str:
    """The job file as text: a regular file of at most MAX_JOB_BYTES, strict UTF-8."""
    try:
        with path.open("rb") as f:
            raw = f.read(MAX_JOB_BYTES + 1)
    except OSError as err:
        raise ConfigError("<file>", str(path), f"cannot read job file: {err.strerror}") from None
    if len(raw) > MAX_JOB_BYTES:
        raise ConfigError("<file>", str(path), f"larger than {MAX_JOB_BYTES} bytes")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError("<file>", str(path), f"not UTF-8 (byte {err.start})") from None


def load_job(path: str | Path, *, overrides: list[str] | None = None) -> JobConfig:
    """Read a job YAML file, apply ``--set`` overrides and validate; see :func:`parse_job`."""
    data = parse_yaml(_read_text(Path(path)), path="<file>", value=str(path))
    if overrides:
        if not isinstance(data, dict):
            raise ConfigError("<root>", type(data).__name__, "a job file must be a YAML mapping")
        data = apply_overrides(data, overrides)
    return parse_job(data)
