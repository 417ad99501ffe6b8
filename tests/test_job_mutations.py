"""Property: a mutated valid job either validates and samples finite contexts, or is refused
with a ConfigError (exit 2 from the CLI) — never another exception."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ctxtree.cli import main
from ctxtree.config import ConfigError
from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import parse_job

from conftest import JOBS

BASES = [
    yaml.safe_load((JOBS / f"{name}.yaml").read_text()) for name in ("demo-toy", "dummy-pendulum")
]
for base in BASES:  # every section present, so mutations reach every schema
    base.setdefault("tree", {}).update(max_depth=1, budget="proportional")
    base.setdefault("clustering", {}).update(k_max=3, seed=0)
    base["training"].update(seed=1, model={"hidden": [32, 32]}, common={"lr": 3e-4})
    base["experiment"] = {"seeds": [0, 1], "episodes": 20}

BOUNDARIES = [0, -1, 1, 2**32, 2**63, 10**9, 10**12, 1e39, -1e39, 1e308, -1e308, 1e-300, 0.5]
ODD_VALUES = st.one_of(
    st.sampled_from(BOUNDARIES),  # first: hypothesis shrinks towards it and draws it most
    st.booleans(),
    st.none(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=20),
    st.sampled_from(["40", "0", "..", ".", "x" * 300, "f1", "ppo", "normal"]),
    st.lists(st.integers(min_value=-5, max_value=300), max_size=3),
    st.dictionaries(st.sampled_from(["a", "mean", "ids"]), st.integers(), max_size=2),
)


def _leaves(node: Any, path: tuple = ()) -> list[tuple]:
    """Every path to a value inside a job document (dict keys and list indices)."""
    out = [path] if path else []
    if isinstance(node, dict):
        for key, value in node.items():
            out += _leaves(value, (*path, key))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            out += _leaves(value, (*path, i))
    return out


def _is_number(job: dict, path: tuple) -> bool:
    node: Any = job
    for key in path:
        node = node[key]
    return isinstance(node, int | float) and not isinstance(node, bool)


@st.composite
def mutated_jobs(draw) -> dict:
    job = copy.deepcopy(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.integers(min_value=1, max_value=3))):
        paths = _leaves(job)
        numbers = [p for p in paths if _is_number(job, p)]
        path = draw(st.sampled_from(numbers) if draw(st.booleans()) else st.sampled_from(paths))
        parent = job
        for key in path[:-1]:
            parent = parent[key]
        action = draw(st.sampled_from(["replace", "replace", "delete", "add"]))
        if action == "replace":
            parent[path[-1]] = draw(ODD_VALUES)
        elif action == "delete":
            del parent[path[-1]]
        elif isinstance(parent, dict):
            parent[draw(st.sampled_from(["bogus", "mu", "n", "seed"]))] = draw(ODD_VALUES)
    return job


@settings(
    max_examples=500,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@given(mutated_jobs())
def test_a_mutant_validates_with_finite_contexts_or_is_refused(job):
    try:
        parsed = parse_job(job)
    except ConfigError as err:
        assert err.path and "\n" not in str(err)
        return
    contexts = sample_contexts(parsed.contexts)
    assert np.isfinite(contexts.observed).all()
    assert all(np.isfinite(v).all() for v in contexts.params.values())


@settings(max_examples=25, deadline=None)
@given(mutated_jobs())
def test_the_cli_answers_a_mutant_with_exit_0_or_2(tmp_path_factory, job):
    path = tmp_path_factory.mktemp("mutant") / "job.yaml"
    path.write_text(yaml.safe_dump(job))
    assert main(["validate", str(path)]) in (0, 2)
