"""Loading a job: YAML (safe_load only) -> schemas -> cross-field checks, or a ConfigError."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from ctxtree.config import ConfigError, JobConfig, first_error, reject_non_finite
from ctxtree.config.checks import check_budget, check_experiment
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
        try:
            node[parts[-1]] = yaml.safe_load(text)
        except yaml.YAMLError as err:
            raise ConfigError(key, text, f"not a valid YAML value: {err}") from None
    return data


def load_job(path: str | Path, *, overrides: list[str] | None = None) -> JobConfig:
    """Read a job YAML file, apply ``--set`` overrides and validate; see :func:`parse_job`."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ConfigError("<file>", str(path), f"cannot read job file: {err.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ConfigError("<file>", str(path), f"not valid YAML: {err}") from None
    if overrides:
        if not isinstance(data, dict):
            raise ConfigError("<root>", type(data).__name__, "a job file must be a YAML mapping")
        data = apply_overrides(data, overrides)
    return parse_job(data)
