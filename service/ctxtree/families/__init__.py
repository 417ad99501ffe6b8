"""The env families ctxtree trains on: one module per family, each holding its
:class:`FamilySpec`, and the registry below (adding a family: its module, imported and
listed in ``FAMILIES`` here).

See ``docs/contributing.md``, "Adding an env family".
"""

from __future__ import annotations

from ctxtree.families import (
    acrobot,
    asset_allocation,
    cartpole,
    mountain_car_continuous,
    pendulum,
    toy,
)
from ctxtree.families.spec import CarlSource, FamilySpec, ParamSpec

FAMILIES: dict[str, FamilySpec] = {
    spec.name: spec
    for spec in (
        pendulum.SPEC,
        cartpole.SPEC,
        acrobot.SPEC,
        mountain_car_continuous.SPEC,
        asset_allocation.SPEC,
        toy.SPEC,
    )
}


def family_spec(name: str) -> FamilySpec:
    """The spec of family ``name`` (KeyError naming the known families)."""
    if name not in FAMILIES:
        raise KeyError(f"unknown env family {name!r}; known: {', '.join(FAMILIES)}")
    return FAMILIES[name]


__all__ = ["FAMILIES", "CarlSource", "FamilySpec", "ParamSpec", "family_spec"]
