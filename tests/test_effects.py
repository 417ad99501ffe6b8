"""The effect check: a feature that drives a simulator parameter must change the MDP."""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

from ctxtree.config.base import ConfigError
from ctxtree.envs.contexts import sample_contexts
from ctxtree.envs.effects import check_effects, measure_effects
from ctxtree.job import load_job, parse_job

from conftest import JOBS


def _acrobot(param: str, *, accept: list[str] | None = None):
    """Transformation-Acrobot with its transformation driving ``param``."""
    data = yaml.safe_load((JOBS / "transformation-acrobot.yaml").read_text())
    data["contexts"]["transformations"][0]["param"] = param
    data["contexts"]["accept_no_effect"] = accept or []
    return parse_job(data)


def test_link_length_2_is_refused_and_link_length_1_accepted_with_the_measured_differences():
    job = _acrobot("LINK_LENGTH_2")
    contexts = sample_contexts(job.contexts)
    (effect,) = measure_effects(job, contexts)
    assert effect.param == "LINK_LENGTH_2" and effect.features == ("c_g2", "c_g1")
    assert effect.varies and effect.low < 1.0 < 2.0 < effect.high
    assert effect.state_difference == 0 and effect.reward_difference == 0
    with pytest.raises(ConfigError) as err:
        check_effects(job, contexts)
    assert "LINK_LENGTH_2" in str(err.value) and "no effect" in str(err.value)
    assert "contexts.features.c_g2" in str(err.value)
    # accepted deliberately, it runs and is reported
    assert not check_effects(_acrobot("LINK_LENGTH_2", accept=["LINK_LENGTH_2"]), contexts)[
        0
    ].has_effect
    for param in ("LINK_LENGTH_1", "LINK_MASS_2"):
        moving = _acrobot(param)
        (moved,) = check_effects(moving, sample_contexts(moving.contexts))
        assert moved.has_effect and moved.state_difference > 0.1, moved.line()


def test_the_corrected_transformation_acrobot_groups_differ_and_the_paper_s_is_marked():
    paper = load_job(JOBS / "transformation-acrobot.yaml")
    assert paper.description.startswith("DEGENERATE")
    assert paper.contexts.accept_no_effect == ["LINK_LENGTH_2"]
    fixed = load_job(JOBS / "transformation-acrobot-mass.yaml")
    contexts = sample_contexts(fixed.contexts)
    masses = contexts.params["LINK_MASS_2"]
    light, heavy = masses[contexts.groups == "light_link"], masses[contexts.groups == "heavy_link"]
    assert light.max() < 1.5 < heavy.min()  # the groups are apart in the driven parameter
    (effect,) = check_effects(fixed, contexts)
    assert effect.has_effect and effect.state_difference > 0.1


def test_an_accepted_parameter_must_be_one_a_feature_drives():
    job = _acrobot("LINK_MASS_2", accept=["LINK_MOI"])
    with pytest.raises(ConfigError, match=r"contexts\.accept_no_effect"):
        check_effects(job, sample_contexts(job.contexts))


def test_validate_refuses_a_feature_without_effect_in_one_line(tmp_path):
    data = yaml.safe_load((JOBS / "transformation-acrobot.yaml").read_text())
    data["contexts"]["accept_no_effect"] = []
    path = tmp_path / "job.yaml"
    path.write_text(yaml.safe_dump(data))
    out = subprocess.run(
        [sys.executable, "-m", "ctxtree", "validate", str(path)], capture_output=True, text=True
    )
    assert out.returncode == 2
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "LINK_LENGTH_2" in lines[0] and "no effect" in lines[0]
    ok = subprocess.run(
        [sys.executable, "-m", "ctxtree", "validate", str(JOBS / "dummy-acrobot.yaml")],
        capture_output=True,
        text=True,
    )
    assert ok.returncode == 0, ok.stderr
    assert "LINK_LENGTH_2" in ok.stdout and "NO EFFECT" in ok.stdout and "accepted" in ok.stdout
    assert "LINK_MASS_2" in ok.stdout and "changes the MDP" in ok.stdout
