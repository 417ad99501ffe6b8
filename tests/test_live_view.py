"""The live view of a growing tree: its lines, and a real run on a terminal redrawing it."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time

import pytest

from ctxtree.tree.live_view import NodeProgress, bar_line, render
from ctxtree.tree.progress import TrialProgress

from conftest import toy_job_file


def _progress(**kw) -> NodeProgress:
    base = dict(
        node_id="0.1",
        env_steps=50_000,
        budget=100_000,
        return_mean=-812.3,
        first_steps=10_000,
        first_at=0.0,
        at=40.0,
    )
    return NodeProgress(**{**base, **kw})


def test_a_bar_shows_the_share_of_the_budget_the_return_and_the_eta():
    line = bar_line(_progress())
    assert "[############------------]" in line  # half of 24
    assert "50,000 / 100,000" in line and "-812.30" in line
    assert "ETA 0:50" in line  # 40k steps in 40 s: 50k to go at 1k/s
    assert _progress().eta_s() == 50.0


def test_an_iteration_that_ended_no_episode_shows_a_dash_not_nan(capsys):
    """Iterations that finish no episode report a NaN return: both views show ``-``."""
    assert "return         -  ETA" in bar_line(_progress(return_mean=float("nan")))
    lines = TrialProgress()
    for ret in (float("nan"), -812.304):
        lines.on_trial_result(
            0, [], None, {"node_id": "0.1", "env_steps": 2000, "return_mean": ret}
        )
    err = capsys.readouterr().err
    assert "node 0.1: 2000 env steps, return -\n" in err and "return -812.30\n" in err
    assert "nan" not in err


def test_the_eta_waits_for_a_rate_and_the_view_lists_the_other_phases():
    assert _progress(env_steps=10_000).eta_s() is None  # one report: no rate yet
    lines = render(
        [_progress()], starting=["0.3"], pending=["0.2"], judging=["0"], judged=["1 (kept)"]
    )
    assert lines[0] == "training (1)" and lines[1].startswith("  0.1")
    assert lines[2:] == [
        "starting (1): 0.3",
        "pending (1): 0.2",
        "judging (1): 0",
        "judged (1): 1 (kept)",
    ]


@pytest.mark.slow
def test_a_run_on_a_terminal_redraws_its_bars_in_place(tmp_path):
    """``ctxtree run`` with stderr on a pseudo-terminal: bars of the training nodes, redrawn
    (cursor moved up, lines cleared), the plain progress lines still above them."""
    job = toy_job_file(tmp_path, env_steps=6000)
    leader, follower = os.openpty()
    env = {**os.environ, "OMP_NUM_THREADS": "1", "RAY_USAGE_STATS_ENABLED": "0"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "ctxtree", "run", str(job), "--run-dir", str(tmp_path / "run")],
        stdout=subprocess.PIPE,
        stderr=follower,
        env=env,
        start_new_session=True,
    )
    os.close(follower)
    chunks, deadline = [], time.time() + 900
    while time.time() < deadline:
        try:
            data = os.read(leader, 65536)
        except OSError:  # the run ended: the terminal closed
            break
        if not data:
            break
        chunks.append(data)
    proc.wait(timeout=60)
    os.close(leader)
    err = b"".join(chunks).decode(errors="replace")
    assert proc.returncode == 0, err[-3000:]
    bars = re.findall(r"  (0(?:\.\d)?) +\[(#*)(-*)\] +([\d,]+) / ([\d,]+) +env steps", err)
    assert {b[0] for b in bars} >= {"0", "0.0", "0.1"}  # every node's bar was shown
    assert any(len(b[1]) == 24 for b in bars)  # and one reached its budget
    assert "\x1b[" in err and "F\x1b[J" in err  # redrawn in place
    assert "node 0: split" in err  # the plain lines stay, above the view
    assert "env steps, return" not in err  # the per-report lines are the bars now
