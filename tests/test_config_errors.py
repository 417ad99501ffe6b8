"""Bad input: exit code 2 and a message naming the field, before anything runs."""

from __future__ import annotations

import copy
import subprocess
import sys
import time

import pytest
import yaml

from ctxtree.cli import main
from ctxtree.config import tracking as tracking_config

from conftest import JOBS, REFUSAL_TIMES, feature, job_dict


def _run(tmp_path, data, capsys) -> str:
    path = tmp_path / "job.yaml"
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
    start = time.perf_counter()
    assert main(["validate", str(path)]) == 2
    REFUSAL_TIMES.append((tmp_path.name, time.perf_counter() - start))
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err  # one line
    return err


def _pend() -> dict:
    return yaml.safe_load((JOBS / "dummy-pendulum.yaml").read_text())


def _set(data: dict, path: list, value) -> dict:
    data = copy.deepcopy(data)
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return data


CASES = {
    "unknown top-level key": (_set(_pend(), ["learning_rate"], 1), "learning_rate"),
    "unknown nested key": (
        _set(_pend(), ["contexts", "features", 0, "mu"], 1),
        "contexts.features[0].mu",
    ),
    "judgement without prune": (
        _set(_set(_pend(), ["tree"], {"prune": False}), ["tree", "keep_child"], "significant"),
        "tree.keep_child = 'significant': needs tree.prune: true",
    ),
    "several continuations judged against the parent": (
        _set(_pend(), ["tree"], {"continuations": 2, "judge_against": "parent"}),
        "tree.continuations = 2: needs tree.judge_against: continued",
    ),
    "a noise margin without a spread": (
        _set(_pend(), ["tree"], {"judge_against": "continued", "noise_margin": "spread"}),
        "tree.noise_margin = 'spread': needs tree.continuations >= 2",
    ),
    "a probe at or after the judgement": (
        _set(_pend(), ["tree"], {"probe_at": 0.5, "judge_at": 0.5}),
        "tree.probe_at = 0.5: must be below tree.judge_at (0.5)",
    ),
    "a judgement at or before the default probe": (
        _set(_pend(), ["tree"], {"judge_at": 0.25}),
        "tree.probe_at = 0.25: must be below tree.judge_at (0.25); null for no probe",
    ),
    "a probe without prune": (
        _set(_pend(), ["tree"], {"prune": False, "probe_at": 0.4}),
        "tree.probe_at = 0.4: needs tree.prune: true",
    ),
    "unknown env family": (_set(_pend(), ["env", "family"], "mujoco"), "env.family"),
    "unknown feature param": (
        _set(_pend(), ["contexts", "features", 0, "name"], "gee"),
        "contexts.features[0].param",
    ),
    "pendulum gravity misnomer": (
        _set(_pend(), ["contexts", "features", 0, "name"], "gravity"),
        "use 'g'",
    ),
    "nan": (
        _set(_pend(), ["contexts", "features", 0, "ranges", 0, "mean"], float("nan")),
        "contexts.features[0].ranges[0].mean",
    ),
    "inf": (
        _set(_pend(), ["contexts", "features", 1, "ranges", 0, "std"], float("inf")),
        "contexts.features[1].ranges[0].std",
    ),
    "negative std": (
        _set(_pend(), ["contexts", "features", 0, "ranges", 0, "std"], -1.0),
        "contexts.features[0].ranges[0]",
    ),
    "n < 1": (_set(_pend(), ["contexts", "n"], 0), "contexts.n"),
    "overlapping ranges": (
        _set(_pend(), ["contexts", "features", 0, "ranges", 1, "ids"], [90, 199]),
        "contexts.features[0].ranges[1].ids",
    ),
    "gap in ranges": (
        _set(_pend(), ["contexts", "features", 0, "ranges", 1, "ids"], [110, 199]),
        "contexts.features[0].ranges",
    ),
    "range past n": (
        _set(_pend(), ["contexts", "features", 0, "ranges", 1, "ids"], [100, 250]),
        "contexts.features[0].ranges[1].ids",
    ),
    "groups with a gap": (
        _set(_pend(), ["contexts", "groups", 1, "ids"], [120, 199]),
        "contexts.groups",
    ),
    "negative gravity": (
        _set(
            _pend(),
            ["contexts", "features", 0, "ranges", 0],
            {"ids": [0, 99], "dist": "constant", "value": -3.0},
        ),
        "contexts.features[0]",
    ),
    # types are not coerced (strict schemas)
    "bool for an int": (_set(_pend(), ["training", "env_steps"], True), "training.env_steps"),
    "bool for depth": (_set(_pend(), ["tree"], {"max_depth": False}), "tree.max_depth"),
    "string for an int": (_set(_pend(), ["training", "env_steps"], "40"), "training.env_steps"),
    "bool for a float": (
        _set(_pend(), ["contexts", "features", 0, "ranges", 0, "mean"], True),
        "contexts.features[0].ranges[0].mean",
    ),
    "string ids": (
        _set(_pend(), ["contexts", "features", 0, "ranges", 0, "ids"], ["0", "99"]),
        "contexts.features[0].ranges[0].ids[0]",
    ),
    # bounds
    "a billion contexts": (_set(_pend(), ["contexts", "n"], 10**9), "contexts.n"),
    "negative contexts seed": (_set(_pend(), ["contexts", "seed"], -1), "contexts.seed"),
    "seed past 2**32": (_set(_pend(), ["training", "seed"], 2**32), "training.seed"),
    "negative clustering seed": (_set(_pend(), ["clustering"], {"seed": -1}), "clustering.seed"),
    "negative width": (
        _set(_pend(), ["training", "model"], {"hidden": [-64, 64]}),
        "training.model.hidden[0]",
    ),
    "zero width": (
        _set(_pend(), ["training", "model"], {"hidden": [0]}),
        "training.model.hidden[0]",
    ),
    "env steps past 1e9": (_set(_pend(), ["training", "env_steps"], 10**10), "training.env_steps"),
    "depth past 8": (_set(_pend(), ["tree"], {"max_depth": 9}), "tree.max_depth"),
    "k past 64": (_set(_pend(), ["clustering"], {"k_max": 65}), "clustering.k_max"),
    "a2c epochs": (
        _set(_pend(), ["training", "a2c"], {"num_epochs": 3}),
        "training.a2c.num_epochs",
    ),
    "a2c minibatches": (
        _set(_pend(), ["training", "a2c"], {"minibatch_size": 64}),
        "training.a2c.minibatch_size",
    ),
    "float32 overflow": (
        _set(
            _pend(),
            ["contexts", "features", 1, "ranges", 0],
            {"ids": [0, 49], "dist": "normal", "mean": 1e39, "std": 1.0},
        ),
        "not finite as float32",
    ),
    "uniform too wide": (
        _set(
            _pend(),
            ["contexts", "features", 1, "ranges", 0],
            {"ids": [0, 49], "dist": "uniform", "low": -1e308, "high": 1e308},
        ),
        "contexts.features[1].ranges[0]",
    ),
    # names
    "name ..": (_set(_pend(), ["name"], ".."), "name"),
    "name .": (_set(_pend(), ["name"], "."), "name"),
    "name too long": (_set(_pend(), ["name"], "x" * 300), "at most 64 characters"),
}


# Every bounded or typed field, with values past its bounds and of the wrong type: the
# refusal names exactly that field.
FIELD_CASES: dict[tuple, list] = {
    ("contexts", "n"): [0, -3, 10**6 + 1, True, "200", 2.5],
    ("contexts", "seed"): [-1, 2**32, False, "0", 1.5],
    ("training", "env_steps"): [0, 10**9 + 1, True, "1000", 1e3],
    ("training", "seed"): [-5, 2**40, "1"],
    ("training", "num_env_runners"): [-1, 1025, True],
    ("training", "resources", "cpus_per_trial"): [0, 1025, 1.5, True],
    ("training", "resources", "cpus_per_env_runner"): [0, "2"],
    ("training", "resources", "num_learners"): [-1, 1025],
    ("training", "resources", "gpus_per_learner"): [-0.5, 65, "1"],
    ("training", "num_envs_per_env_runner"): [0, 4097, "4"],
    ("training", "model", "embedding_dim"): [0, 4097, True],
    ("training", "common", "lr"): [0, -1e-3, "1e-3", True],
    ("training", "common", "gamma"): [0, 1.5, True],
    ("training", "common", "train_batch_size"): [0, 10**6 + 1, "64"],
    ("training", "common", "num_epochs"): [0, 1001],
    ("training", "ppo", "clip_param"): [0, -0.2, "0.2"],
    ("tree", "max_depth"): [-1, 9, True, "2"],
    ("tree", "epsilon"): [-2, 2, "0.5"],
    ("tree", "min_cluster_size"): [0, True],
    ("tree", "prune_episodes"): [5, 10**6 + 1],
    ("tree", "prune_alpha"): [0, 1, 1.5],
    ("tree", "prune"): ["yes", 1],
    ("tree", "min_node_steps"): [0, True],
    ("tree", "rule"): ["magic", 1],
    ("tree", "keep_child"): ["pooled", True],
    ("tree", "continuations"): [0, 5, True],
    ("tree", "noise_margin"): ["sd", 1],
    ("clustering", "k"): [1, 65, True],
    ("clustering", "n_init"): [0, 1001],
    ("clustering", "silhouette_sample"): [99],
    ("clustering", "method"): ["spectral"],
    ("experiment", "episodes"): [1, 10**6 + 1, True],
    ("experiment", "n_mc"): [1, "100"],
    ("experiment", "eval_seed"): [-1],
    ("env", "max_episode_steps"): [0, 100_001, "200"],
    ("name",): ["", "a b", "-x", "x/y", "é", 42],
    ("tracking", "logger"): ["neptune", 1, True],
}
FIELD_CASE_LIST = [(path, v) for path, values in FIELD_CASES.items() for v in values]


def _nested(data: dict, path: tuple, value) -> dict:
    data = copy.deepcopy(data)
    node = data
    for key in path[:-1]:
        node = node.setdefault(key, {})
    node[path[-1]] = value
    return data


@pytest.mark.parametrize(("path", "value"), FIELD_CASE_LIST, ids=repr)
def test_every_bounded_field_refuses_values_past_its_bounds_and_of_other_types(
    path, value, tmp_path, capsys
):
    err = _run(tmp_path, _nested(_pend(), path, value), capsys)
    assert f": {'.'.join(path)} = " in err, err


@pytest.mark.parametrize(
    ("tracking", "field"),
    [
        ({"logger": "mlflow", "uri": ""}, "tracking.uri"),
        ({"logger": "mlflow", "project": ""}, "tracking.project"),
        ({"logger": "mlflow", "url": "http://x"}, "tracking.url"),
        ({"uri": "http://x"}, "tracking.logger"),
    ],
)
def test_bad_tracking_sections_are_refused(tracking, field, tmp_path, capsys):
    assert f": {field} = " in _run(tmp_path, {**_pend(), "tracking": tracking}, capsys)


def test_a_tracker_that_is_not_installed_is_refused_before_training(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(tracking_config.PACKAGES, "wandb", "ctxtree_no_such_package")
    err = _run(tmp_path, {**_pend(), "tracking": {"logger": "wandb"}}, capsys)
    assert "tracking.logger = 'wandb'" in err and "pip install ctxtree_no_such_package" in err


@pytest.mark.parametrize("name", list(CASES))
def test_bad_job_is_refused_naming_the_field(name, tmp_path, capsys):
    data, needle = CASES[name]
    err = _run(tmp_path, data, capsys)
    assert needle in err, err


@pytest.mark.parametrize(
    ("family", "param", "value"),
    [
        ("cartpole", "masspole", -0.1),
        ("cartpole", "length", -1.0),
        ("pendulum", "m", -2.0),
        ("acrobot", "LINK_MASS_1", 0.0),
        ("asset_allocation", "buy_1", 1.0),
        ("asset_allocation", "sell_2", -0.01),
    ],
)
def test_non_physical_values_are_refused(family, param, value, tmp_path, capsys):
    data = job_dict(family, features=[feature(param, dist="constant", value=value)])
    err = _run(tmp_path, data, capsys)
    assert "contexts.features[0]" in err and param in err and repr(value) in err, err


def test_transformation_must_name_transformation_features(tmp_path, capsys):
    data = job_dict(
        "pendulum",
        features=[feature("a", "dummy")],
        transformations=[{"param": "g", "terms": {"a": 1.0}}],
    )
    assert "contexts.transformations[0].terms" in _run(tmp_path, data, capsys)


def test_parameter_set_twice_is_refused(tmp_path, capsys):
    data = job_dict(
        "pendulum",
        features=[feature("g"), feature("c", "transformation")],
        transformations=[{"param": "g", "terms": {"c": 1.0}}],
    )
    assert "already set" in _run(tmp_path, data, capsys)


def test_yaml_is_never_evaluated(tmp_path, capsys):
    text = "name: !!python/object/apply:os.system ['touch pwned']\n"
    err = _run(tmp_path, text, capsys)
    assert "not valid YAML" in err
    assert not (tmp_path / "pwned").exists()


PENDULUM_TEXT = (JOBS / "dummy-pendulum.yaml").read_text()
YAML_CASES = {
    "duplicate key": (PENDULUM_TEXT + "training: {env_steps: 5}\n", "duplicate key 'training'"),
    "alias": ("a: &x [1]\nb: *x\n", "anchors and aliases"),
    "alias bomb": (
        "a: &a ['lol','lol']\nb: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]\nc: &c [*b,*b,*b,*b,*b]\n",
        "anchors and aliases",
    ),
    "python tag": ("!!python/object/apply:os.system ['true']\n", "not valid YAML"),
}


@pytest.mark.parametrize("name", list(YAML_CASES))
def test_yaml_that_could_mislead_or_explode_is_refused(name, tmp_path, capsys):
    text, needle = YAML_CASES[name]
    err = _run(tmp_path, text, capsys)
    assert needle in err and err.count("\n") == 1, err  # one line


def test_not_utf8_and_too_large_files_are_refused(tmp_path, capsys):
    path = tmp_path / "latin1.yaml"
    path.write_bytes("name: caf\xe9\n".encode("latin-1"))
    assert main(["validate", str(path)]) == 2
    assert "not UTF-8" in capsys.readouterr().err
    big = tmp_path / "big.yaml"
    big.write_text(PENDULUM_TEXT + "#" * (2 << 20))
    assert main(["validate", str(big)]) == 2
    assert "larger than" in capsys.readouterr().err


def test_not_a_mapping(tmp_path, capsys):
    assert "mapping" in _run(tmp_path, "- 1\n- 2\n", capsys)


def test_missing_file(tmp_path, capsys):
    assert main(["validate", str(tmp_path / "nope.yaml")]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_exit_code_from_a_real_process(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(_set(_pend(), ["contexts", "n"], -5)))
    out = tmp_path / "ctx.parquet"
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "ctxtree", "contexts", str(path), "--out", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    REFUSAL_TIMES.append(("a refusal in a fresh process", time.perf_counter() - start))
    assert proc.returncode == 2
    assert "contexts.n" in proc.stderr and proc.stdout == ""
    assert not out.exists()


def test_settings_rllib_refuses_are_caught_before_training(tmp_path, capsys):
    data = yaml.safe_load((JOBS / "demo-toy.yaml").read_text())
    data["training"]["ppo"] = {"minibatch_size": 5000}
    err = _run(tmp_path, data, capsys)
    assert "training.ppo" in err and "minibatch_size" in err


def test_a_stored_prune_off_job_validates_again():
    """A run directory stores the job with every field set (``job.json``): a job with
    ``tree.prune: false`` and the judgement's defaults must read back."""
    from ctxtree.config.checks import check_tree
    from ctxtree.job import parse_job

    job = parse_job(_set(_pend(), ["tree"], {"prune": False}))
    stored = parse_job(job.model_dump(mode="json", by_alias=True))
    assert stored == job
    check_tree(stored)  # what a run checks before it trains (and an experiment per cell)
