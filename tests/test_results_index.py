"""scripts/results_index.py: the tree variants' same-seed comparison with the paper's tree."""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

from conftest import ROOT

sys.path.insert(0, str(ROOT / "scripts"))
import results_index


def _job(root: Path, name: str, algo1: dict[int, float], env_steps: int) -> Path:
    """A job directory with the two tables ``variant_lines`` reads (algo1 and a base)."""
    job = root / name
    job.mkdir()
    rows = [
        {"algorithm": "ppo", "seed": s, "method": "algo1", "value": v} for s, v in algo1.items()
    ]
    rows += [{"algorithm": "ppo", "seed": s, "method": "base", "value": 0.0} for s in algo1]
    pd.DataFrame(rows).to_csv(job / "cells_train.csv", index=False)
    results = [
        {"algorithm": "ppo", "method": "algo1", "value": 0.0, "env_steps": env_steps},
        {"algorithm": "ppo", "method": "base", "value": 0.0, "env_steps": 100},
    ]
    pd.DataFrame(results).to_csv(job / "results_train.csv", index=False)
    return job


def test_a_variant_is_compared_with_the_paper_tree_on_the_seeds_both_ran(tmp_path):
    """Seed 2 ran only in the variant: the difference is over seeds 0 and 1, per seed."""
    paper = _job(tmp_path, "pend", {0: -10.0, 1: -20.0}, env_steps=200)
    spread = _job(tmp_path, "pend-spread", {0: -4.0, 1: -22.0, 2: 50.0}, env_steps=250)
    lone = _job(tmp_path, "other-earned", {0: 1.0}, env_steps=100)  # no paper tree: no row
    lines = results_index.variant_lines([paper, spread, lone])
    rows = [line for line in lines if line.startswith("| pend")]
    # per seed +6 and -2: mean 2, t interval over 2 seeds 2 +- 12.706 * 4
    assert rows == ["| pend | ppo | spread | 2 | 2.0 [-48.8, 52.8] | 1 / 1 | 1.25 |"]
    assert not [line for line in lines if line.startswith("| other")]


def test_the_run_column_is_the_exit_status_line_wherever_run_md_has_it(tmp_path):
    """A replayed job's RUN.md lists its splits after the exit status: the row still says
    how the report was made, not the last split."""
    job = _job(tmp_path, "pend-best", {0: 1.0}, env_steps=100)
    (job / "RUN.md").write_text("# how\n\nexit status 0; wall time 2 min\n\n    seed0 0: kept\n")
    assert results_index.setting_and_variant(job.name) == ("pend", "best")
    assert results_index.run_line(job) == "exit status 0; wall time 2 min"
    (job / "RUN.md").write_text("# how\n\nstill running\n")
    assert results_index.run_line(job) == "still running"


def _answer_job(root: Path, name: str, algo1: list[float]) -> Path:
    """A job directory with what ``answer_lines`` reads: algo1 and the fair base per seed."""
    job = root / name
    job.mkdir()
    rows = [
        {"algorithm": "ppo", "seed": s, "method": m, "value": v, "p_paired": None, "diff": None}
        for s, a in enumerate(algo1)
        for m, v in (("algo1", a), ("base_fair-f1", 0.0))
    ]
    pd.DataFrame(rows).to_csv(job / "cells_train.csv", index=False)
    results = [
        {"algorithm": "ppo", "method": "algo1", "value": 1.0},
        {"algorithm": "ppo", "method": "base_fair-f1", "value": 0.0},
    ]
    pd.DataFrame(results).to_csv(job / "results_train.csv", index=False)
    return job


def test_a_variant_on_fewer_settings_is_set_beside_the_paper_tree_on_those(tmp_path):
    """The paper tree ran on two settings, the matched tree on one: the matched tree's line
    also gives the paper tree's aggregate over that one setting alone."""
    jobs = [
        _answer_job(tmp_path, "pend", [1.0, 1.0, 1.0]),
        _answer_job(tmp_path, "acro", [-1.0, -1.0, -1.0]),
        _answer_job(tmp_path, "pend-matched", [2.0, 2.0, 2.0]),
    ]
    lines = results_index.answer_lines(tmp_path, sorted(jobs))
    (matched,) = [line for line in lines if line.startswith("- **matched tree**")]
    (paper,) = [line for line in lines if line.startswith("- **paper tree**")]
    assert "2 settings" in paper and "the paper tree on the same" not in paper
    # each setting's spread of method means is 1 (results_train: algo1 1, the fair base 0)
    assert "= +2.000" in matched and "the paper tree on the same 1 setting: +1.000" in matched


def test_a_variant_on_other_seeds_says_so_beside_the_paper_tree(tmp_path):
    jobs = [
        _answer_job(tmp_path, "pend", [1.0, 1.0, 1.0]),
        _answer_job(tmp_path, "acro", [-1.0, -1.0, -1.0]),
        _answer_job(tmp_path, "pend-fresh", [2.0, 2.0, 2.0]),
    ]
    cells = pd.read_csv(jobs[2] / "cells_train.csv")
    cells.assign(seed=cells["seed"] + 5).to_csv(jobs[2] / "cells_train.csv", index=False)
    lines = results_index.answer_lines(tmp_path, sorted(jobs))
    (fresh,) = [line for line in lines if line.startswith("- **fresh tree**")]
    assert "the paper tree on the same 1 setting, other training seeds: +1.000" in fresh


def test_a_variant_on_every_setting_but_other_seeds_is_still_set_beside_the_paper_tree(
    tmp_path,
):
    """Where a variant covers the paper tree's settings on the same seeds its line is the
    comparison; on other seeds the paper tree's aggregate is named beside it."""
    jobs = [
        _answer_job(tmp_path, "pend", [1.0, 1.0, 1.0]),
        _answer_job(tmp_path, "pend-earned", [3.0, 3.0, 3.0]),
        _answer_job(tmp_path, "pend-fresh", [2.0, 2.0, 2.0]),
    ]
    cells = pd.read_csv(jobs[2] / "cells_train.csv")
    cells.assign(seed=cells["seed"] + 5).to_csv(jobs[2] / "cells_train.csv", index=False)
    lines = results_index.answer_lines(tmp_path, sorted(jobs))
    (earned,) = [line for line in lines if line.startswith("- **earned tree**")]
    (fresh,) = [line for line in lines if line.startswith("- **fresh tree**")]
    assert "the paper tree on the same" not in earned
    assert "the paper tree on the same 1 setting, other training seeds: +1.000" in fresh


def test_the_default_tree_is_given_on_fresh_seeds_beside_its_replay_and_both(tmp_path):
    """<job>-fresh (seeds 5, 6) beside <job>-best (seeds 0, 1) and the four seeds together;
    a setting with no run on fresh seeds has no row, one with only the probed tree's has."""
    jobs = [
        _answer_job(tmp_path, "pend-best", [2.0, 4.0]),
        _answer_job(tmp_path, "acro-best", [1.0, 1.0]),
    ]
    fresh = _answer_job(tmp_path, "pend-fresh", [1.0, 3.0])
    cells = pd.read_csv(fresh / "cells_train.csv")
    cells.assign(seed=cells["seed"] + 5).to_csv(fresh / "cells_train.csv", index=False)
    lines = results_index.default_lines([*jobs, fresh])
    rows = [line for line in lines if line.startswith("| pend")]
    # replayed: mean 3 +- 12.706 * 1; fresh: 2 +- 12.706; both: mean 2.5, sd 1.291, t3 3.182
    assert rows == [
        "| pend | ppo | 3.0 [-9.7, 15.7], 0 / 0 of 2 | 2.0 [-10.7, 14.7], 0 / 0 of 2 "
        "| 2.5 [0.4, 4.6], 0 / 0 of 4 | not run | not run |"
    ]
    paper = _answer_job(tmp_path, "pend-paper-fresh", [0.0, 2.0])
    cells = pd.read_csv(paper / "cells_train.csv")
    cells.assign(seed=cells["seed"] + 5).to_csv(paper / "cells_train.csv", index=False)
    probe = _answer_job(tmp_path, "pend-probe-fresh", [4.0, 4.0])
    cells = pd.read_csv(probe / "cells_train.csv")
    cells.assign(seed=cells["seed"] + 5).to_csv(probe / "cells_train.csv", index=False)
    lines = results_index.default_lines([*jobs, fresh, paper])
    (row,) = [line for line in lines if line.startswith("| pend")]
    assert row.endswith("| 1.0 [-11.7, 13.7], 0 / 0 of 2 | not run |"), row
    lines = results_index.default_lines([*jobs, fresh, paper, probe])
    (row,) = [line for line in lines if line.startswith("| pend")]
    assert row.endswith("| 1.0 [-11.7, 13.7], 0 / 0 of 2 | 4.0 [4.0, 4.0], 0 / 0 of 2 |"), row
    assert not [line for line in lines if line.startswith("| acro")]
    assert "seeds 0, 1)" in lines[2] and "seeds 5, 6)" in lines[2]
    acro_probe = _answer_job(tmp_path, "acro-probe-fresh", [-2.0, -2.0])
    lines = results_index.default_lines([*jobs, fresh, paper, probe, acro_probe])
    (row,) = [line for line in lines if line.startswith("| acro")]
    assert row == (
        "| acro | ppo | 1.0 [1.0, 1.0], 0 / 0 of 2 | not run | - | not run "
        "| -2.0 [-2.0, -2.0], 0 / 0 of 2 |"
    ), row
