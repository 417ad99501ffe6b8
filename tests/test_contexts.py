"""Context sets: seeding, sampled statistics, simulator parameters, Parquet and the CLI."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest

from ctxtree.cli import main
from ctxtree.envs.contexts import ContextSet, read_contexts, sample_contexts
from ctxtree.job import load_job, parse_job

from conftest import JOBS, feature, job_dict


def _pendulum(seed: int):
    return sample_contexts(
        load_job(JOBS / "dummy-pendulum.yaml").contexts.model_copy(update={"seed": seed})
    )


def test_same_seed_same_set_different_seed_different_set():
    a, b, c = _pendulum(0), _pendulum(0), _pendulum(1)
    np.testing.assert_array_equal(a.observed, b.observed)
    np.testing.assert_array_equal(a.params["g"], b.params["g"])
    assert not np.allclose(a.observed, c.observed)


def test_dummy_pendulum_statistics_match_the_paper_setting():
    cs = _pendulum(0)
    g, dummy = cs.params["g"], cs.observed[:, 1]
    assert abs(g[:100].mean() - 10) < 0.3 and abs(g[:100].std() - 1) < 0.2
    assert abs(g[100:].mean() - 50) < 1.5 and abs(g[100:].std() - 5) < 1.0
    assert abs(dummy[50:150].mean() - 400) < 36 and abs(dummy[50:150].std() - 120) < 25
    low = np.r_[dummy[:50], dummy[150:]]
    assert abs(low.mean() - 10) < 1.0 and abs(low.std() - 3) < 0.7
    assert "dummy" not in cs.params, "a dummy feature must never become a simulator parameter"
    assert list(cs.groups[:100]) == ["low_g"] * 100 and list(cs.groups[100:]) == ["high_g"] * 100


def test_uniform_and_constant_laws():
    job = parse_job(
        job_dict(
            "cartpole",
            n=4000,
            features=[
                feature("gravity", n=4000, dist="uniform", low=5.0, high=15.0),
                feature("d", "dummy", n=4000, dist="constant", value=3.5),
            ],
        )
    )
    cs = sample_contexts(job.contexts)
    grav = cs.params["gravity"]
    assert grav.min() >= 5 and grav.max() <= 15 and abs(grav.mean() - 10) < 0.2
    assert np.all(cs.observed[:, 1] == 3.5)


def test_transformation_sets_the_linear_combination():
    cs = sample_contexts(load_job(JOBS / "transformation-pendulum.yaml").contexts)
    j1, j2 = cs.feature_names.index("c_g1"), cs.feature_names.index("c_g2")
    expected = cs.observed[:, j2].astype(np.float64) - cs.observed[:, j1]
    np.testing.assert_allclose(cs.params["g"], expected, rtol=1e-5)
    assert cs.params["g"][:100].mean() < 15 and cs.params["g"][100:].mean() > 40


def test_subset_keeps_ids_and_rows():
    cs = _pendulum(0)
    sub = cs.subset([150, 3])
    assert sub.ids.tolist() == [150, 3]
    np.testing.assert_array_equal(sub.observed[0], cs.observed[150])
    with pytest.raises(KeyError, match="999"):
        cs.subset([999])


def test_payload_and_arrow_round_trip():
    cs = _pendulum(0)
    for back in (ContextSet.from_payload(cs.to_payload()), ContextSet.from_arrow(cs.to_arrow())):
        np.testing.assert_array_equal(back.observed, cs.observed)
        np.testing.assert_array_equal(back.params["g"], cs.params["g"])
        assert list(back.groups) == list(cs.groups)


def test_cli_contexts_writes_every_column(tmp_path, capsys):
    out = tmp_path / "ctx.parquet"
    assert main(["contexts", str(JOBS / "transformation-pendulum.yaml"), "--out", str(out)]) == 0
    table = pq.read_table(out)
    assert table.num_rows == 200
    assert set(table.column_names) == {
        "context_id",
        "feature_c_g1",
        "feature_c_g2",
        "param_g",
        "group",
    }
    assert table.schema.metadata[b"ctxtree.schema_version"] == b"1"
    assert read_contexts(out).params["g"].shape == (200,)
    assert "wrote 200 contexts" in capsys.readouterr().out


@pytest.mark.parametrize("path", sorted(JOBS.glob("*.yaml")), ids=lambda p: p.stem)
def test_every_job_file_validates(path, capsys):
    assert main(["validate", str(path)]) == 0
    assert "config hash" in capsys.readouterr().out
