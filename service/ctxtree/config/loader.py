"""The YAML a job is written in, read strictly: no duplicate keys, no anchors or aliases.

Duplicate keys would let a second ``training:`` silently replace the first; a few hundred
bytes of nested aliases expand to gigabytes. Everything else is YAML's safe loader: nothing
in a job is imported or evaluated.
"""

from __future__ import annotations

from collections.abc import Hashable
from typing import Any

import yaml
from yaml.constructor import ConstructorError
from yaml.nodes import MappingNode

from ctxtree.config.base import ConfigError

MAX_JOB_BYTES = 1 << 20
"""Largest job file (1 MiB; the seven jobs are under 2 kB)."""


class JobLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` without duplicate keys, anchors or aliases."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
            raise yaml.MarkedYAMLError(
                None, None, "anchors and aliases are not allowed in a job", event.start_mark
            )
        return super().compose_node(parent, index)

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        if isinstance(node, MappingNode):
            seen: set = set()
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=deep)
                if not isinstance(key, Hashable):
                    continue  # SafeLoader refuses it below ("found unhashable key")
                if key in seen:
                    raise ConstructorError(
                        None, None, f"duplicate key {key!r}", key_node.start_mark
                    )
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


def parse_yaml(text: str, *, path: str, value: str) -> Any:
    """One YAML document through :class:`JobLoader`.

    Raises:
        ConfigError: at ``path`` (the file, or an override's key), one line naming the
            problem and where it is.
    """
    try:
        return yaml.load(text, Loader=JobLoader)
    except yaml.YAMLError as err:
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ConfigError(path, value, f"not valid YAML: {problem}{where}"[:300]) from None
