"""Benchmarks that cannot rot: every bench runs (its smoke mode), its records are well formed,
bench/README.md's table is the results', and SB3's two views of a job are the same env."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from ctxtree.envs import env_config
from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import load_job
from ctxtree.provenance import cpu_model

from conftest import JOBS, ROOT

BENCH = ROOT / "bench"
sys.path.insert(0, str(BENCH))
SCRIPTS = sorted(
    p.name for p in BENCH.glob("*.py") if 'if __name__ == "__main__":' in p.read_text()
)
RECORD_KEYS = {"name", "metric", "value", "unit", "target", "pass", "date", "command", "details"}
TOOLS = {"readme_table.py"}  # scripts that write no record


def _check_record(record: dict) -> None:
    assert set(record) == RECORD_KEYS, record.keys()
    assert (record["target"] is None) == (record["pass"] is None), (
        f"{record['name']}: target {record['target']!r} with pass {record['pass']!r}"
    )
    assert record["pass"] in (True, False, None)


@pytest.mark.parametrize("script", sorted(set(SCRIPTS) - TOOLS))
def test_every_bench_runs_in_its_smoke_mode(script, tmp_path):
    env = {**os.environ, "BENCH_RESULTS_DIR": str(tmp_path), "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(
        [sys.executable, str(BENCH / script), "--smoke"],
        cwd=BENCH,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    records = [json.loads(p.read_text()) for p in tmp_path.glob("*.json")]
    assert records, f"{script} --smoke wrote no record"
    for record in records:
        _check_record(record)
        assert record["details"]["smoke"] is True


def test_a_record_names_the_machine_by_its_cpu_model(tmp_path, monkeypatch):
    """Ratios measured on two CPU models are not comparable, so every record says which."""
    import common

    monkeypatch.setenv(common.RESULTS_ENV, str(tmp_path))
    path = common.write_result(
        name="probe",
        metric="m",
        value=1.0,
        unit="x",
        target=None,
        passed=None,
        details={},
        smoke=True,
    )
    record = json.loads(path.read_text())
    _check_record(record)
    assert record["details"]["machine"].startswith(f"{cpu_model()} (")
    assert record["details"]["machine"].endswith(f"{os.cpu_count()} CPUs")


def test_committed_results_are_well_formed_and_not_smoke_runs():
    for path in sorted((BENCH / "results").glob("*.json")):
        record = json.loads(path.read_text())
        _check_record(record)
        assert path.stem == record["name"]
        assert not record["details"].get("smoke"), f"{path.name} is a smoke run"


def test_bench_readme_table_is_generated_from_the_results():
    import readme_table

    readme = (BENCH / "README.md").read_text()
    assert readme == readme_table.with_table(readme, readme_table.table()), (
        "bench/README.md's table is stale: run python bench/readme_table.py"
    )
    for path in (BENCH / "results").glob("*.json"):
        assert f"(results/{path.name})" in readme


def test_sb3_sees_the_same_env_on_the_numpy_vector_env_and_the_carl_envs():
    """Equal seeds and actions: the SB3 adapter over the numpy vector env and a DummyVecEnv
    of the single CARL-backed envs give equal observations, rewards, ends and last
    observations (SB3's same-step autoreset), the context part standardised in both."""
    from sb3_env import identical_vec_env, user_vec_env

    job = load_job(JOBS / "dummy-cartpole.yaml")
    contexts = sample_contexts(job.contexts)
    cfg = env_config(
        family=job.env.family, contexts=contexts, max_episode_steps=job.env.max_episode_steps
    )
    a = identical_vec_env(cfg, num_envs=4, seed=7)
    b = user_vec_env(cfg, num_envs=4, seed=7)
    obs_a, obs_b = a.reset(), b.reset()
    ctx = slice(0, contexts.observed.shape[1])
    assert abs(obs_a[:, ctx].mean()) < 3 and obs_a.dtype == np.float32
    rng = np.random.default_rng(0)
    ended = 0
    for t in range(300):
        np.testing.assert_allclose(obs_a, obs_b, atol=1e-5, err_msg=f"step {t}")
        actions = rng.integers(0, 2, size=4)
        obs_a, r_a, d_a, info_a = a.step(actions)
        obs_b, r_b, d_b, info_b = b.step(actions)
        np.testing.assert_allclose(r_a, r_b)
        np.testing.assert_array_equal(d_a, d_b)
        for i in np.flatnonzero(d_a):
            ended += 1
            np.testing.assert_allclose(
                info_a[i]["terminal_observation"], info_b[i]["terminal_observation"], atol=1e-5
            )
            assert info_a[i]["TimeLimit.truncated"] == info_b[i]["TimeLimit.truncated"]
    assert ended >= 8
