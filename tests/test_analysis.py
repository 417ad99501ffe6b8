"""The report's statistics from stored episode tables, against scipy and hand computations."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pyarrow as pa
import pytest
from scipy import stats

from ctxtree.experiments.analysis import cell_rows, group_table, load_experiment, summary_table
from ctxtree.experiments.report import md_table, verdicts
from ctxtree.job import load_job
from ctxtree.run_dir import RunDir

from conftest import JOBS

GROUPS = ["low"] * 6 + ["high"] * 14  # unequal: the paper composite weights by size


def _cell(seed: int, rng: np.random.Generator) -> dict[str, list[dict]]:
    """Synthetic tables of one cell: algo1 (2 leaves by group) and base (1 policy)."""
    ids = np.arange(20)
    seeds = rng.integers(0, 1000, 20)
    algo1 = rng.normal(-200, 10, 20) + np.where(np.array(GROUPS) == "high", -1000, 0)
    base = algo1 - 30 + rng.normal(0, 5, 20)
    episodes, clusters = [], []
    for method, returns in (("algo1", algo1), ("base", base)):
        for c, s, r in zip(ids, seeds, returns, strict=True):
            policy = ("0.0" if GROUPS[c] == "low" else "0.1") if method == "algo1" else "base"
            row = {"algorithm": "ppo", "seed": seed, "method": method, "split": "train"}
            episodes.append(
                row
                | {"protocol": "paired", "policy": policy, "context_id": int(c)}
                | {"group": GROUPS[c], "episode_seed": int(s), "return": float(r)}
            )
            clusters.append(row | {"context_id": int(c), "policy": policy, "group": GROUPS[c]})
    for policy, mean in (("0.0", -200.0), ("0.1", -1200.0), ("base", -730.0)):
        method = "base" if policy == "base" else "algo1"
        for i, r in enumerate(rng.normal(mean, 20, 10)):
            episodes.append(
                {"algorithm": "ppo", "seed": seed, "method": method, "split": "train"}
                | {"protocol": "paper", "policy": policy, "context_id": i}
                | {"group": GROUPS[i], "episode_seed": i, "return": float(r)}
            )
    methods = [
        {"algorithm": "ppo", "seed": seed, "method": m, "env_steps": 1000, "wall_s": 1.0}
        for m in ("algo1", "base")
    ]
    return {"episodes": episodes, "clusters": clusters, "methods": methods}


@pytest.fixture
def experiment(tmp_path):
    job = load_job(JOBS / "toy-comparison.yaml", overrides=["experiment.seeds=[0,1,2]"])
    RunDir(tmp_path).bind(job, start=lambda: None)
    rng = np.random.default_rng(0)
    for seed in (0, 1, 2):
        cell = RunDir(tmp_path).cell(f"ppo-seed{seed}")
        for name, rows in _cell(seed, rng).items():
            cell.write_table(f"{name}.parquet", pa.Table.from_pylist(rows))
    return load_experiment(str(tmp_path))


def test_per_seed_rows_match_scipy_and_the_papers_composite(experiment):
    rows = cell_rows(experiment).set_index(["seed", "method"])
    ep = experiment.episodes
    for seed in (0, 1, 2):
        part = ep[(ep["seed"] == seed) & (ep["protocol"] == "paired")]
        a = part[part["method"] == "algo1"].sort_values("context_id")["return"].to_numpy()
        b = part[part["method"] == "base"].sort_values("context_id")["return"].to_numpy()
        assert rows.loc[(seed, "base"), "p_paired"] == pytest.approx(stats.ttest_rel(a, b).pvalue)
        assert rows.loc[(seed, "base"), "diff"] == pytest.approx((a - b).mean())
        paper = ep[(ep["seed"] == seed) & (ep["protocol"] == "paper") & (ep["method"] == "algo1")]
        by_policy = paper.groupby("policy")["return"]
        means, ses = by_policy.mean(), by_policy.std(ddof=1) / np.sqrt(by_policy.count())
        w = pd.Series({"0.0": 6 / 20, "0.1": 14 / 20})  # cluster sizes, not episode counts
        assert rows.loc[(seed, "algo1"), "paper_value"] == pytest.approx((w * means).sum())
        assert rows.loc[(seed, "algo1"), "paper_se"] == pytest.approx(
            np.sqrt((w**2 * ses**2).sum())
        )
        assert abs((w * means).sum() - means.mean()) > 100  # the weighting matters here
        assert rows.loc[(seed, "algo1"), "ari"] == pytest.approx(1.0)


def test_summary_is_the_mean_over_seeds_with_a_t_interval(experiment):
    per_seed = cell_rows(experiment)
    summary = summary_table(experiment).set_index("method")
    v = per_seed[per_seed["method"] == "algo1"]["value"].to_numpy()
    half = stats.t.ppf(0.975, 2) * v.std(ddof=1) / np.sqrt(3)
    assert summary.loc["algo1", "value"] == pytest.approx(v.mean())
    assert summary.loc["algo1", "seed_low"] == pytest.approx(v.mean() - half)
    assert summary.loc["base", "algo1_wins_paired"] == 3  # base is 30 worse on every episode
    assert summary.loc["base", "p_paired"].count(",") == 2  # one p-value per seed
    text = "\n".join(verdicts(summary.reset_index()))
    assert "significantly above (p < 0.05) in 3/3 seeds and below in 0/3 (paired)" in text
    assert summary.loc["base", "algo1_losses_paired"] == 0
    assert md_table(summary.reset_index()[["method", "value"]]).count("\n") == 3


def test_group_table_has_one_column_per_true_group(experiment):
    g = group_table(experiment).set_index("method")
    assert set(g.columns) >= {"low", "high"}
    assert g.loc["algo1", "low"] > g.loc["algo1", "high"] + 500
    assert isinstance(g, pd.DataFrame)
