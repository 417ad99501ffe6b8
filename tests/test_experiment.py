"""The whole comparison on the Figure 2 toy, through `ctxtree run` and `ctxtree report`."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib import image

from ctxtree.envs.contexts import ContextSet
from ctxtree.experiments.baselines import load_baseline
from ctxtree.run_dir import RunDir
from ctxtree.tree.store import TreeStore

from conftest import ALL_METHODS, JOBS

CELL = "ppo-seed0"


def _run_comparison(run_dir: Path, overrides: list[str]) -> None:
    """``ctxtree run`` of the toy comparison with job overrides; it must succeed."""
    args = [a for o in overrides for a in ("--set", o)]
    proc = _ctxtree("run", str(JOBS / "toy-comparison.yaml"), "--run-dir", str(run_dir), *args)
    assert proc.returncode == 0, proc.stderr[-3000:]


def _ctxtree(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "RAY_USAGE_STATS_ENABLED": "0"}
    return subprocess.run(
        [sys.executable, "-m", "ctxtree", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=1200,
    )


def _tracked(run_dir: Path) -> list[str]:
    """The toy comparison's job and its MLflow file store beside ``run_dir``."""
    uri = (run_dir.parent / "mlruns").as_uri()
    tracking = ("tracking.logger=mlflow", f"tracking.uri={uri}")
    return [str(JOBS / "toy-comparison.yaml"), *(a for s in tracking for a in ("--set", s))]


@pytest.fixture(scope="module")
def experiment(tmp_path_factory):
    """The toy comparison, every trial also logged to MLflow (a file store beside the run)."""
    run_dir = tmp_path_factory.mktemp("exp") / "run"
    proc = _ctxtree("run", *_tracked(run_dir), "--run-dir", str(run_dir))
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = _ctxtree("report", str(run_dir))
    assert report.returncode == 0, report.stderr[-3000:]
    return run_dir, proc.stdout


def _results(run_dir: Path, split: str = "train") -> pd.DataFrame:
    return pd.read_csv(run_dir / "report" / f"results_{split}.csv").set_index("method")


def test_embedded_clustering_finds_the_true_groups_and_direct_clustering_does_not(experiment):
    run_dir, stdout = experiment
    res = _results(run_dir)
    assert res.loc["algo1", "ari"] >= 0.9
    assert res.loc["direct", "ari"] <= 0.1
    assert res.loc["oracle", "ari"] == pytest.approx(1.0)
    assert "pi_algo1" in stdout and "pi_direct-cluster" in stdout  # the headline table


def test_the_trackers_runs_are_grouped_by_what_they_train(experiment):
    """The baselines train as side trials of the tree's experiment: each MLflow run is
    tagged with its own group, the tree's nodes "<cell>/algo1", the baselines' theirs."""
    import mlflow

    run_dir, _ = experiment
    client = mlflow.MlflowClient(tracking_uri=(run_dir.parent / "mlruns").as_uri())
    experiment_id = client.get_experiment_by_name("toy-comparison").experiment_id
    runs = client.search_runs([experiment_id])
    groups = {r.data.params["node_id"]: r.data.tags["ctxtree.group"] for r in runs}
    cell = run_dir / "cells" / CELL
    tree_ids = set(TreeStore(str(cell / "algo1")).read_nodes().nodes)
    baseline_ids = set(TreeStore(str(cell / "baselines")).read_nodes().nodes)
    assert tree_ids & set(groups) and baseline_ids <= set(groups) <= tree_ids | baseline_ids
    assert {groups[i] for i in tree_ids & set(groups)} == {f"{CELL}/algo1"}
    assert {groups[i] for i in baseline_ids} == {f"{CELL}/baselines"}


def test_every_method_plays_the_same_paired_episodes(experiment):
    run_dir, _ = experiment
    ep = pd.read_parquet(run_dir / "cells" / CELL / "episodes.parquet")
    for split, part in ep[ep["protocol"] == "paired"].groupby("split"):
        sets = {
            m: sorted(zip(g["context_id"], g["episode_seed"], strict=True))
            for m, g in part.groupby("method")
        }
        assert len(sets) == 9 and len(next(iter(sets.values()))) == 200, split
        assert all(s == sets["algo1"] for s in sets.values()), split
        per_group = part[part["method"] == "algo1"]["group"].value_counts()
        assert per_group.to_dict() == {"c2_low": 100, "c2_high": 100}  # stratified


def test_training_contexts_reach_their_leaf_and_unseen_ones_their_rule(experiment):
    run_dir, _ = experiment
    cell = run_dir / "cells" / CELL
    cl = pd.read_parquet(cell / "clusters.parquet")
    tree = TreeStore(str(cell / "algo1")).read_tree()
    leaf_of = {c: n.node_id for n in tree.leaves() for c in n.members}
    algo1 = cl[(cl["method"] == "algo1") & (cl["split"] == "train")]
    assert all(leaf_of[c] == p for c, p in zip(algo1["context_id"], algo1["policy"], strict=True))
    held = cl[cl["split"] == "held_out"]
    oracle = held[held["method"] == "oracle"]
    assert oracle.groupby("group")["policy"].nunique().eq(1).all()
    assert oracle.groupby("policy")["group"].nunique().eq(1).all()
    # held-out contexts near a cluster's centre reach it: algo1's leaves follow the true groups
    a1 = held[held["method"] == "algo1"]
    assert (
        a1.groupby("policy")["group"].agg(lambda g: g.value_counts().iloc[0] / len(g)).min() > 0.9
    )
    direct = load_baseline("direct", str(cell / "baselines"))
    ctx = ContextSet.from_arrow(RunDir(run_dir).read_table("held_out.parquet"))
    train = TreeStore(str(run_dir)).read_contexts()
    centres = {k: train.subset(m).observed.mean(axis=0) for k, m in direct.clusters.items()}
    keys = list(centres)
    nearest = np.array(
        [keys[int(np.argmin([np.sum((x - centres[k]) ** 2) for k in keys]))] for x in ctx.observed]
    )
    assert (direct.route(ctx) == nearest).all()


def test_the_critic_matched_oracle_is_algo1_when_the_tree_finds_the_true_groups(experiment):
    """Same clusters, same critic, same budget and seed, both from scratch (the job's
    ``tree.init: scratch``): oracle-f1 trains algo1's leaves again, so every paired episode
    returns the same; the F0 oracle differs (the critic)."""
    run_dir, stdout = experiment
    assert _results(run_dir).loc["algo1", "ari"] == pytest.approx(1.0)
    ep = pd.read_parquet(run_dir / "cells" / CELL / "episodes.parquet")
    paired = ep[(ep["protocol"] == "paired") & (ep["split"] == "train")]
    table = paired.pivot_table(
        index=["context_id", "episode_seed"], columns="method", values="return"
    )
    assert np.allclose(table["algo1"], table["oracle-f1"], atol=1e-9)
    assert not np.allclose(table["algo1"], table["oracle"])
    assert "is the F1 critic" in stdout and "does clustering pay?" in stdout


def test_with_continued_children_the_f1_oracle_starts_from_the_root_as_they_do(tmp_path):
    """Children that start as their root continued (``tree.init: continue``): the F1 oracle's
    policies restore the same root and train the same budget on the same (true) groups, so
    they play algo1's leaves again, episode for episode, and count the root's env steps;
    the F0 oracle, whose critic the root does not have, starts from scratch."""
    run_dir = tmp_path / "continued"
    overrides = [
        "tree.init=continue",
        "experiment.methods=[algo1,oracle]",
        "experiment.baseline_architecture=[f0,f1]",
        "experiment.held_out=false",
        "experiment.generalisation=false",
    ]
    _run_comparison(run_dir, overrides)
    cell = run_dir / "cells" / CELL
    root = TreeStore(str(cell / "algo1")).read_tree().nodes["0"]
    baselines = TreeStore(str(cell / "baselines")).read_tree().nodes
    assert {baselines[f"oracle-f1.{i}"].start_steps for i in range(2)} == {root.env_steps}
    assert {baselines[f"oracle.{i}"].start_steps for i in range(2)} == {0}
    ep = pd.read_parquet(cell / "episodes.parquet")
    paired = ep[(ep["protocol"] == "paired") & (ep["split"] == "train")]
    table = paired.pivot_table(
        index=["context_id", "episode_seed"], columns="method", values="return"
    )
    assert np.allclose(table["algo1"], table["oracle-f1"], atol=1e-9)
    m = pd.read_parquet(cell / "methods.parquet").set_index("method")
    own = sum(baselines[f"oracle-f1.{i}"].env_steps for i in range(2))
    assert m.loc["oracle-f1", "env_steps"] == root.env_steps + own == m.loc["algo1", "env_steps"]


def test_budgets_fair_base_gets_the_trees_total(experiment):
    run_dir, _ = experiment
    m = pd.read_parquet(run_dir / "cells" / CELL / "methods.parquet").set_index("method")
    tree_steps = m.loc["algo1", "env_steps"]
    assert tree_steps >= 3 * 8000  # root and two children
    assert tree_steps <= m.loc["base_fair", "env_steps"] < tree_steps + 1000  # one batch over
    assert 8000 <= m.loc["base", "env_steps"] < 9000


def test_baselines_train_in_the_trees_experiment_while_its_root_trains_alone(experiment):
    """One Tune experiment per cell: a baseline takes the CPU the root leaves idle (pi_base
    starts before the root ends), base_fair only once the tree is finished, and every
    baseline's checkpoint is found from its store (in the tree's experiment, a sibling)."""
    run_dir, _ = experiment
    cell = run_dir / "cells" / CELL
    tree = TreeStore(str(cell / "algo1")).read_tree().nodes
    baselines = TreeStore(str(cell / "baselines")).read_tree().nodes
    assert baselines["base"].trial_start < tree["0"].trial_end
    assert baselines["base_fair"].trial_start >= max(n.trial_end for n in tree.values())
    raw = pd.read_parquet(cell / "baselines" / "nodes.parquet")
    assert raw["checkpoint"].str.startswith("../algo1/tune/tree/").all()
    assert all(Path(n.trained_checkpoint()).is_dir() for n in baselines.values())
    assert not (cell / "baselines" / "tune").exists()


def test_report_renders_tables_plots_and_index(experiment):
    run_dir, _ = experiment
    report = run_dir / "report"
    for split in ("train", "held_out", "interpolation", "extrapolation"):
        res = _results(run_dir, split)
        assert list(res.index) == ALL_METHODS
        assert res[["value", "se", "paper_value", "paper_se"]].notna().all().all()
        assert res.drop(index="algo1")["p_paired"].notna().all()
    groups = pd.read_csv(report / "groups_train.csv")
    assert {"c2_low", "c2_high"} <= set(groups.columns)
    pngs = sorted(report.glob("*.png"))
    assert {p.name for p in pngs} >= {
        f"scatter_{CELL}.png",
        f"curves_{CELL}.png",
        f"tree_{CELL}.png",
        "groups_ppo.png",
        "learning_ppo.png",
        "answer_ppo.png",
    }
    for png in pngs:
        pixels = image.imread(png)
        assert pixels.shape[0] > 200 and pixels.shape[1] > 300, png.name
        assert pixels[..., :3].std() > 0.05, f"{png.name} is blank"
    index = (report / "index.html").read_text()
    assert all(f"src='{p.name}'" in index for p in pngs)
    md = (report / "report.md").read_text()
    assert "| pi_algo1 |" in md and "Single training seed" in md
    # the answer first, then what the run trained with (from the run's own record)
    sections = [line for line in md.splitlines() if line.startswith("## ")]
    assert sections[:2] == ["## ppo: the answer", "## Trained with"], sections[:3]
    assert "**algo1 - fair F1 base: " in md and "resolved   ppo: " in md and "code       " in md
    assert "machine    " in md and " CPUs" in md
    spend = pd.read_csv(report / "tree_spend.csv").set_index("cell")
    nodes = pd.read_parquet(run_dir / "cells" / CELL / "algo1" / "nodes.parquet")
    assert spend.loc[CELL, "tree_env_steps"] == nodes["env_steps"].sum()
    assert 0 <= spend.loc[CELL, "undone_env_steps"] <= spend.loc[CELL, "tree_env_steps"]


def test_the_report_renders_in_a_real_browser(experiment):
    """Chromium (Debian's package, driven by Playwright): images load, links resolve, tables."""
    from playwright.sync_api import sync_playwright

    run_dir, _ = experiment
    report = run_dir / "report"
    chromium = shutil.which("chromium")
    assert chromium, "the browser test needs Debian's chromium (make test installs it as root)"
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        try:
            page = browser.new_page()
            errors: list[str] = []
            page.on("requestfailed", lambda r: errors.append(r.url))
            page.goto((report / "index.html").as_uri(), wait_until="load")
            images = page.eval_on_selector_all(
                "img", "els => els.map(e => [e.getAttribute('src'), e.naturalWidth])"
            )
            links = page.eval_on_selector_all("a", "els => els.map(e => e.getAttribute('href'))")
            ids = set(page.eval_on_selector_all("[id]", "els => els.map(e => e.id)"))
            tables = page.eval_on_selector_all(
                "table",
                "els => els.map(t => [t.rows.length, t.rows[0].cells.length,"
                " t.getBoundingClientRect().width, t.innerText.includes('|')])",
            )
        finally:
            browser.close()
    assert errors == []
    assert {src for src, _ in images} == {p.name for p in report.glob("*.png")}
    assert all(width > 100 for _, width in images), images  # decoded, not a broken icon
    anchors = [h for h in links if h.startswith("#")]
    assert len(anchors) >= 5 and all(h[1:] in ids for h in anchors)
    assert all((report / h).is_file() for h in links if not h.startswith("#"))
    assert "results_train.csv" in links
    assert len(tables) >= 3  # results on training and held-out contexts, returns per group
    for rows, columns, width, raw_markdown in tables:
        assert rows >= 2 and columns >= 2 and width > 100 and not raw_markdown


def test_rerun_skips_the_finished_cell_and_a_changed_job_is_refused(experiment, tmp_path):
    run_dir, _ = experiment
    before = (run_dir / "cells" / CELL / "episodes.parquet").stat().st_mtime_ns
    untracked = str(JOBS / "toy-comparison.yaml")  # where it logs is not what it trains
    again = _ctxtree("run", untracked, "--run-dir", str(run_dir))
    assert again.returncode == 0, again.stderr[-2000:]
    assert "done before, skipped" in again.stderr
    changed = _ctxtree(
        "run", *_tracked(run_dir), "--run-dir", str(run_dir), "--set", "experiment.episodes=50"
    )
    assert changed.returncode == 2 and "config hash" in changed.stderr
    assert (run_dir / "cells" / CELL / "episodes.parquet").stat().st_mtime_ns == before


def _run_tables(*args: str) -> subprocess.CompletedProcess:
    script = Path(__file__).resolve().parents[1] / "scripts" / "run_tables.py"
    return subprocess.run(
        [sys.executable, str(script), *args], capture_output=True, text=True, timeout=120
    )


@pytest.mark.slow
def test_saved_tables_resume_the_run_and_its_report_on_a_fresh_checkout(experiment, tmp_path):
    """scripts/run_tables.py: what reproduce.sh commits so a job survives a lost ``runs/``."""
    run_dir, _ = experiment
    saved, fresh, walls = tmp_path / "saved", tmp_path / "fresh", tmp_path / "job.walls"
    walls.write_text("start 100\n")  # an invocation still running when the tables are saved
    assert _run_tables("save", str(run_dir), str(saved), "--walls", str(walls)).returncode == 0
    assert not list(saved.rglob("tune")) and (saved / "cells" / CELL / "methods.parquet").exists()
    assert (saved / "walls").read_text().splitlines()[-1].startswith("killed")
    restored = _run_tables("restore", str(saved), str(fresh), "--walls", str(tmp_path / "w"))
    assert restored.returncode == 0 and (tmp_path / "w").read_text().startswith("start 100")
    again = _ctxtree("run", *_tracked(run_dir), "--run-dir", str(fresh))
    assert again.returncode == 0 and "done before, skipped" in again.stderr, again.stderr[-2000:]
    assert _ctxtree("report", str(fresh), "--out", str(tmp_path / "report")).returncode == 0
    expected = pd.read_csv(run_dir / "report" / "results_train.csv")
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "report" / "results_train.csv"), expected)
    assert _run_tables("restore", str(saved), str(fresh)).returncode != 0  # never over a run
    (fresh / "cells" / CELL / "methods.parquet").unlink()  # the cell is unfinished now
    assert _run_tables("save", str(fresh), str(saved)).returncode == 0
    assert not (saved / "cells").exists() and (saved / "job.json").exists()


def test_saved_tables_leave_the_writer_s_lease_behind(tmp_path):
    """A run saved while it trains (``reproduce.sh --save``) holds its writer's lease: who
    writes a run is not one of its tables."""
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "job.json").write_text("{}")
    (run_dir / "lease.json").write_text('{"pid": 1}')
    assert _run_tables("save", str(run_dir), str(tmp_path / "saved")).returncode == 0
    assert {p.name for p in (tmp_path / "saved").iterdir()} == {"job.json"}


def test_report_of_a_plain_tree_run(experiment, tmp_path):
    run_dir, _ = experiment
    proc = _ctxtree("report", str(run_dir / "cells" / CELL / "algo1"), "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert {"tree.png", "curves.png", "scatter.png", "index.html"} <= {
        p.name for p in tmp_path.iterdir()
    }
    bad = _ctxtree("report", str(tmp_path / "nothing"))
    assert bad.returncode == 2 and "does not exist" in bad.stderr


@pytest.mark.slow
def test_report_of_a_budget_pilot_with_pi_base_only(tmp_path):
    """scripts/reproduce.sh's pilots train pi_base alone: no clustering to draw."""
    run_dir = tmp_path / "pilot"
    overrides = [
        "experiment.methods=[base]",
        "training.env_steps=2000",
        "experiment.held_out=false",
    ]
    _run_comparison(run_dir, overrides)
    report = _ctxtree("report", str(run_dir))
    assert report.returncode == 0, report.stderr[-3000:]
    md = (run_dir / "report" / "report.md").read_text()
    assert "learning curves per method" in md and "90% of its gain" in md
    assert not list((run_dir / "report").glob("scatter_*.png"))
