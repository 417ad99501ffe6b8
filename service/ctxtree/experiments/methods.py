"""The methods a comparison reports: each baseline once per critic it is trained with.

A method's name is its family (``algo1``, ``base``, ``direct``, ``oracle``, ``base_fair``)
with the critic as a suffix where it is not the paper's: the baselines' F0 critic has no
suffix (``base``), their F1 critic does (``base-f1``); Algorithm 1 is always F1 (``algo1``).
With ``experiment.baseline_architecture: [f0, f1]`` (the default) every baseline runs with
both, so that ``algo1`` vs ``oracle-f1`` measures the clustering alone and ``base-f1`` vs
``base`` the critic alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

from ctxtree.config.experiment import METHODS, Method
from ctxtree.config.training import Architecture

LABELS = {
    "algo1": "pi_algo1",
    "base": "pi_base",
    "direct": "pi_direct-cluster",
    "oracle": "oracle composite",
    "base_fair": "pi_base (fair budget)",
}
"""How tables name each family."""


@dataclass(frozen=True)
class MethodName:
    """A reported method: its family and the critic its policies were trained with."""

    family: Method
    critic: Architecture

    @classmethod
    def of(cls, family: Method, critic: Architecture) -> MethodName:
        """A family with a critic ("f0" or "f1"); algo1 has F1 whatever is asked."""
        return cls(family, "f1" if family == "algo1" else critic)

    @classmethod
    def parse(cls, name: str) -> MethodName:
        """Inverse of :attr:`name` ("base-f1" -> base with F1)."""
        family, _, critic = name.partition("-")
        if family not in METHODS or critic not in ("", "f0", "f1"):
            raise ValueError(f"not a method name: {name!r}")
        return cls.of(cast(Method, family), cast(Architecture, critic or "f0"))

    @property
    def name(self) -> str:
        if self.family == "algo1" or self.critic == "f0":
            return self.family
        return f"{self.family}-{self.critic}"

    @property
    def label(self) -> str:
        """The table label, e.g. "pi_base (F1 critic)"."""
        base = LABELS[self.family]
        if self.family == "algo1" or self.critic == "f0":
            return base
        return f"{base} with F1 critic"

    @property
    def rank(self) -> tuple[int, str]:
        """Table order: families as in METHODS, F0 before F1."""
        return METHODS.index(self.family), self.critic


def label(name: str) -> str:
    """The table label of a method name."""
    return MethodName.parse(name).label


def ordered(names) -> list[str]:
    """Distinct method names in table order."""
    return sorted(set(names), key=lambda n: MethodName.parse(n).rank)


def expand(families: list[Method], critics: list[Architecture]) -> list[str]:
    """Method names of ``families``, each baseline once per critic, in table order."""
    names = [MethodName.of(f, c).name for f in families for c in critics]
    return ordered(names)
