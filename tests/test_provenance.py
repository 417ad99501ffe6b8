"""What ran is on record: resolved settings and the environment in every run directory, and a
resume whose resolved settings changed is refused naming the first difference."""

from __future__ import annotations

from dataclasses import replace

import pytest

from ctxtree.config.base import ConfigError
from ctxtree.envs.contexts import sample_contexts
from ctxtree.families import FAMILIES
from ctxtree.job import load_job
from ctxtree.provenance import TRACKING_HASHED, first_difference, settings_hash
from ctxtree.run_dir import JOB_FILE, PROVENANCE_FILE, RunDir
from ctxtree.tree.node import NodeRecord
from ctxtree.tree.store import TreeState, TreeStore

from conftest import JOBS


def _start(run_dir: str, job) -> bool:
    contexts = sample_contexts(job.contexts)
    root = NodeRecord("0", None, 0, job.training.algorithm, n_contexts=len(contexts))
    root.members = [int(c) for c in contexts.ids]
    return TreeStore(run_dir).start_or_resume(job, contexts, TreeState(nodes={"0": root})).resumed


def test_a_run_records_every_resolved_hyperparameter_and_where_it_ran(tmp_path):
    job = load_job(JOBS / "toy-comparison.yaml")
    run = str(tmp_path / "run")
    assert not _start(run, job)
    stored = RunDir(run).read_json(JOB_FILE)
    assert stored["config_hash"] == settings_hash(job)
    hyper = stored["resolved"]["hyperparameters"]
    assert set(hyper) == set(job.experiment.algorithms or [job.training.algorithm])
    for algo, values in hyper.items():
        nulls = [
            k
            for k, v in values.items()
            if v is None and not (algo == "a2c" and k == "minibatch_size")
        ]
        assert not nulls, (algo, nulls)
        assert values["lr"] > 0 and values["gamma"] > 0
    assert stored["job"]["training"]["ppo"]["lr"] is None  # as written: left to the defaults
    env = RunDir(run).read_json(PROVENANCE_FILE)
    assert env["packages"]["ray"] and env["packages"]["torch"] and env["python"]
    assert env["commit"] and env["cpu_count"] >= 1 and "OMP_NUM_THREADS" in env["threads"]
    assert env["cpu_model"] and env["cpu_model"] != "unknown"


def test_a_changed_default_refuses_the_resume_naming_it(tmp_path, monkeypatch):
    job = load_job(JOBS / "demo-toy.yaml")
    run = str(tmp_path / "run")
    _start(run, job)
    assert _start(run, job)  # unchanged: resumes
    before = RunDir(run).read_json(JOB_FILE)
    toy = FAMILIES["toy"]
    changed = {**toy.training_defaults, "*": {**toy.training_defaults["*"], "gamma": 0.5}}
    monkeypatch.setitem(FAMILIES, "toy", replace(toy, training_defaults=changed))
    with pytest.raises(ConfigError) as err:
        _start(run, job)
    message = str(err.value)
    assert "hyperparameters.ppo.gamma: stored 0.9, now 0.5" in message
    assert "default changed" in message
    assert RunDir(run).read_json(JOB_FILE) == before  # nothing stored was touched


def _tracked(job, uri: str | None):
    tracking = None if uri is None else {"logger": "mlflow", "uri": uri}
    return job.model_validate({**job.model_dump(by_alias=True), "tracking": tracking})


def test_a_run_resumes_logging_elsewhere_and_a_changed_setting_is_still_refused(tmp_path):
    """Where a run logs is not what it trains: the tracking section is out of the hash."""
    job = load_job(JOBS / "demo-toy.yaml")
    run = str(tmp_path / "run")
    assert not _start(run, _tracked(job, "sqlite:///a.db"))
    assert _start(run, job) and _start(run, _tracked(job, "sqlite:///b.db"))
    assert settings_hash(job) == settings_hash(_tracked(job, "sqlite:///a.db"))
    changed = job.model_copy(update={"training": job.training.model_copy(update={"seed": 7})})
    with pytest.raises(ConfigError, match="--run-dir"):
        _start(run, _tracked(changed, "sqlite:///a.db"))


def test_a_run_started_when_tracking_was_hashed_resumes_with_its_section(tmp_path):
    """Runs started before tracking left the hash hold one that covers it: they resume with
    the same section, and not with another."""
    job = _tracked(load_job(JOBS / "demo-toy.yaml"), "sqlite:///a.db")
    run = str(tmp_path / "run")
    _start(run, job)
    stored = RunDir(run).read_json(JOB_FILE)
    legacy = settings_hash(job, exclude=TRACKING_HASHED)
    assert legacy != stored["config_hash"]
    RunDir(run).write_json(JOB_FILE, {**stored, "config_hash": legacy})
    assert _start(run, job)
    with pytest.raises(ConfigError, match="config hash"):
        _start(run, _tracked(job, "sqlite:///b.db"))


def test_first_difference_names_the_path():
    assert (
        first_difference({"a": {"b": 1, "c": 2}}, {"a": {"b": 1, "c": 3}}) == "a.c: stored 2, now 3"
    )
    assert first_difference({"a": 1}, {"a": 1}) is None


def test_a_bound_directory_without_its_tree_files_is_refused(tmp_path):
    job = load_job(JOBS / "demo-toy.yaml")
    run = tmp_path / "run"
    _start(str(run), job)
    (run / "nodes.parquet").unlink()
    (run / "members.parquet").unlink()
    with pytest.raises(ConfigError) as err:
        _start(str(run), job)
    assert "tree files are missing" in str(err.value)
    assert "members.parquet, nodes.parquet" in str(err.value)
    assert (run / JOB_FILE).exists()  # nothing else removed
