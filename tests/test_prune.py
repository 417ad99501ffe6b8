"""A split must pay (tree.prune): splits whose children are no better than their parent are
undone, useful ones kept, and a context set without structure leaves the root a leaf."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from scipy import stats

from ctxtree.config import JobConfig
from ctxtree.config.tree import TreeConfig
from ctxtree.experiments.prune_text import prune_summary, spend_row
from ctxtree.job import load_job, parse_job
from ctxtree.statistics import PairedComparison
from ctxtree.tree.composite import CompositePolicy
from ctxtree.tree.driver import run_job
from ctxtree.tree.node import NodeRecord, NodeRole, NodeStatus, Verdict
from ctxtree.tree.prune import apply_verdict
from ctxtree.tree.store import TreeState, TreeStore
from ctxtree.tree.verdict import (
    ChildResult,
    ChildRuns,
    SplitVerdict,
    beats_parent,
    best_alternative,
    child_result,
    judge_split,
    net_gain,
)
from ctxtree.tree.view import render_tree

from conftest import JOBS


def test_a_child_beats_its_parent_only_when_better_and_significant():
    def cmp(diff: float, p: float) -> PairedComparison:
        return PairedComparison(diff, p, diff - 1, diff + 1)

    assert beats_parent(cmp(0.5, 0.01), 0.05)
    assert not beats_parent(cmp(0.5, 0.2), 0.05)
    assert not beats_parent(cmp(-0.5, 0.001), 0.05)  # significantly worse is not better


PAPER_VERDICT = {
    "judge_against": "parent",
    "undo": "whole",
    "keep_child": "significant",
    "net_gain_test": "point",
}
"""The paper tree's verdict rule (no longer the default, pinned: the tests read as that rule)."""


def _verdict(*children: tuple[float, int, float], margin: float = 0.0, **tree):
    """The verdict on a split whose children are (child - alternative, contexts, p), by the
    paper tree's rule unless ``tree`` says otherwise; each child's episodes are 100
    differences of that mean and a spread that matches p."""
    kids = [
        NodeRecord(f"0.{i}", "0", 1, "a2c", n_contexts=n, vs_parent=d)
        for i, (d, n, _) in enumerate(children)
    ]
    results = {}
    for k, (d, _, p) in zip(kids, children, strict=True):
        z = max(stats.norm.isf(p / 2), 1e-3)  # |mean| / se of 100 episodes
        noise = np.random.default_rng(0).standard_normal(100)
        noise = (noise - noise.mean()) / noise.std(ddof=1)
        diffs = d + noise * abs(d) / z * 10  # se = sd / 10
        results[k.node_id] = ChildResult(PairedComparison(d, p, d - 1, d + 1), diffs)
    config = TreeConfig(**(PAPER_VERDICT | tree))
    return judge_split(kids, results, config, margin=margin)


def _judged_split(*, kept: int) -> TreeState:
    """A root split in two, judged against its continuation: the first ``kept`` children
    kept, the others' contexts back to the continuation."""
    state = TreeState()
    state.nodes["0"] = NodeRecord("0", None, 0, "ppo", "done", 200, env_steps=1000)
    cont = NodeRecord("0.c", "0", 1, "ppo", "done", 200, env_steps=600)
    cont.role = NodeRole.CONTINUATION
    state.nodes["0.c"] = cont
    for i in range(2):
        kid = NodeRecord(f"0.{i}", "0", 1, "ppo", "done", 100, env_steps=300, vs_parent=1.0)
        kid.acts_with = None if i < kept else "0.c"
        state.nodes[kid.node_id] = kid
    return state


def test_the_spend_counts_a_continuation_that_acts_for_no_context():
    """A split whose children are all kept leaves its continuation unused: its env steps
    are the cost of the judgement; under partial undo the continuation acts and is used."""
    whole = spend_row(_judged_split(kept=2))
    assert whole["tree_env_steps"] == 2200 and whole["undone_env_steps"] == 0
    assert whole["unused_continuation_env_steps"] == 600
    partial = spend_row(_judged_split(kept=1))
    assert partial["undone_env_steps"] == 300 and partial["unused_continuation_env_steps"] == 0


def test_a_split_pays_only_when_a_child_beats_the_parent_and_the_children_gain_in_total():
    """Cases seen in the converged rerun (child - parent, contexts, p), the earlier rule."""
    assert _verdict((77.3, 100, 1e-33), (155.0, 100, 1e-13)).kept == ("0.0", "0.1")
    assert _verdict((-104.8, 100, 1e-4), (138.7, 100, 1e-4)).kept == ("0.0", "0.1")
    assert not _verdict((1.31, 50, 0.001), (-0.01, 100, 0.3), (-363.9, 50, 1e-4)).pays
    assert not _verdict((7.58, 100, 0.02), (-51.0, 100, 0.10)).pays  # net -21.7
    assert not _verdict((5.0, 100, 0.2), (3.0, 100, 0.3)).pays  # no child significant
    kids = [
        NodeRecord("0.0", "0", 1, "ppo", n_contexts=50, vs_parent=4.0),
        NodeRecord("0.1", "0", 1, "ppo", n_contexts=150, vs_parent=-1.0),
    ]
    assert net_gain(kids) == (50 * 4.0 - 150 * 1.0) / 200


def test_partial_undo_keeps_the_children_that_pay_and_gives_back_the_others():
    """Dummy-Pendulum seed 3 (-104.8 and +138.7, both p < 1e-4): kept whole by the earlier
    rule; partial undo keeps only the child that is better."""
    verdict = _verdict((-104.8, 100, 1e-4), (138.7, 100, 1e-4), undo="partial")
    assert verdict.kept == ("0.1",) and verdict.undone == ("0.0",)
    assert verdict.net_gain.mean_difference == pytest.approx(138.7 / 2)  # 0.0 counts 0
    assert verdict.net_gain.ci_low > 0
    # Dummy-Pendulum seed 0 (+7.58 p 0.02, -51.0 p 0.10, net -21.7): only 0.0 stays
    assert _verdict((7.58, 100, 0.02), (-51.0, 100, 0.10), undo="partial").kept == ("0.0",)


def test_the_net_gain_interval_refuses_a_gain_within_noise():
    """A point gain (+2.5 net) whose interval includes 0 pays by its point estimate only."""
    children = ((9.0, 100, 0.04), (-4.0, 100, 0.5))
    assert _verdict(*children).pays
    verdict = _verdict(*children, net_gain_test="interval")
    assert not verdict.pays and verdict.net_gain.ci_low < 0 < verdict.net_gain.mean_difference
    assert "do not gain" in verdict.reason


def test_a_net_gain_whose_interval_starts_at_zero_is_undone_and_says_zero():
    """Children tied with their alternative on all but one episode each (CartPole at its cap):
    the net gain's interval starts at exactly 0, which is not above 0, and reads "0", not "+0"."""
    kids = [NodeRecord(f"0.{i}", "0", 1, "ppo", n_contexts=50, vs_parent=0.05) for i in range(2)]
    ties = np.r_[np.zeros(99), 5.0]
    results = {k.node_id: ChildResult(PairedComparison(0.05, 0.3, -0.05, 0.15), ties) for k in kids}
    tree = TreeConfig(**(PAPER_VERDICT | {"net_gain_test": "interval", "keep_child": "ahead"}))
    verdict = judge_split(kids, results, tree, margin=0.0)
    assert verdict.net_gain.ci_low == 0 and not verdict.pays
    assert "(net +0.05 [0, +" in verdict.reason and "+0 " not in verdict.reason, verdict.reason


def test_children_ahead_pay_together_when_their_pooled_gain_is_significant():
    """Dummy-CartPole-500 seed 2 (+3.4 and +4.3, neither significant alone): undone by the
    per-child test, kept when the pooled net gain's interval decides; a child behind its
    alternative still goes back under partial undo, and a pooled gain within noise pays
    under neither rule."""
    children = ((3.4, 100, 0.07), (4.3, 100, 0.06))
    earned = {"undo": "partial", "net_gain_test": "interval"}
    assert not _verdict(*children, **earned).pays
    verdict = _verdict(*children, **earned, keep_child="ahead")
    assert verdict.kept == ("0.0", "0.1") and verdict.net_gain.ci_low > 0
    mixed = _verdict((3.4, 100, 0.01), (-2.0, 100, 0.4), **earned, keep_child="ahead")
    assert mixed.kept == ("0.0",) and mixed.undone == ("0.1",)
    noise = _verdict((1.0, 100, 0.6), (0.5, 100, 0.8), **earned, keep_child="ahead")
    assert not noise.pays and "do not gain" in noise.reason
    behind = _verdict((-1.0, 100, 0.6), (-0.5, 100, 0.8), **earned, keep_child="ahead")
    assert not behind.pays and "no child beat the parent (best" in behind.reason


def test_a_gain_within_the_continuations_spread_does_not_pay():
    """The no-structure Pendulum (children +55.2 and +22.5 against the better of two
    continuations, 84 and 116 contexts, whose spread was 33.9): the net gain's interval is
    above 0, so the split pays without a margin, but its lower bound is not above what
    retraining alone moved; a gain well beyond the spread still pays."""
    children = ((55.2, 84, 8e-4), (22.5, 116, 1.6e-3))
    earned = {"undo": "partial", "net_gain_test": "interval", "keep_child": "ahead"}
    assert _verdict(*children, **earned).kept == ("0.0", "0.1")
    verdict = _verdict(*children, **earned, margin=33.9)
    assert not verdict.pays and verdict.net_gain.ci_low < 33.9 < verdict.net_gain.ci_high
    assert "beyond the continuations' spread 33.9" in verdict.reason
    strong = ((155.2, 84, 1e-8), (122.5, 116, 1e-8))
    assert _verdict(*strong, **earned, margin=33.9).kept == ("0.0", "0.1")


def test_children_are_judged_against_the_best_continuation_on_their_contexts():
    """Two continuations: the better one on the children's episodes, each child's mean
    weighted by its contexts, is the alternative (not the better one on the larger child
    alone, nor the mean of both); a child ahead of the luckier continuation only is not."""
    kids = [NodeRecord("0.0", "0", 1, "ppo", n_contexts=30), NodeRecord("0.1", "0", 1, "ppo")]
    kids[1].n_contexts = 10
    ones = np.ones(50)
    runs = {  # continuation .c2 is behind on 0.0's contexts but far ahead on 0.1's
        "0.0": ChildRuns(child=5 * ones, alternatives={"0.c": 4 * ones, "0.c2": 3 * ones}, seed=1),
        "0.1": ChildRuns(child=5 * ones, alternatives={"0.c": 0 * ones, "0.c2": 8 * ones}, seed=2),
    }
    choice = best_alternative(kids, runs, parent_id="0")
    assert choice.node_id == "0.c2"  # (30 x 3 + 10 x 8) / 40 = 4.25 > (30 x 4 + 0) / 40 = 3
    assert choice.spread == pytest.approx(1.25)
    assert child_result(runs["0.0"], choice.node_id).comparison.mean_difference == 2.0
    assert child_result(runs["0.1"], choice.node_id).comparison.mean_difference == -3.0
    one = {k: ChildRuns(r.child, {"0.c": r.alternatives["0.c"]}, r.seed) for k, r in runs.items()}
    assert best_alternative(kids, one, parent_id="0") == ("0.c", None)


def test_the_parent_ahead_of_its_continuation_by_noise_is_not_the_alternative():
    """``judge_against: best`` takes the parent as it stands only when it is ahead of its
    continuation with the weighted difference's 95% interval above 0: 1 ahead in returns
    that spread by 20 over 50 episodes per child is noise, and the continuation stays;
    20 ahead is not."""
    kids = [NodeRecord("0.0", "0", 1, "ppo", n_contexts=30), NodeRecord("0.1", "0", 1, "ppo")]
    kids[1].n_contexts = 10
    rng = np.random.default_rng(0)

    def runs(lead: float) -> dict[str, ChildRuns]:
        out = {}
        for i, k in enumerate(kids):
            cont = rng.normal(-200.0, 20.0, 50)
            root = cont + lead + rng.normal(0.0, 20.0, 50)
            out[k.node_id] = ChildRuns(child=cont, alternatives={"0": root, "0.c": cont}, seed=i)
        return out

    close = runs(1.0)
    score = {
        a: sum(close[k.node_id].alternatives[a].mean() * k.n_contexts for k in kids)
        for a in ("0", "0.c")
    }
    assert score["0"] > score["0.c"]  # ahead by the point estimate
    assert best_alternative(kids, close, parent_id="0") == ("0.c", None)
    assert best_alternative(kids, runs(20.0), parent_id="0") == ("0", None)


def test_the_parent_as_it_stands_is_the_alternative_when_its_continuation_got_worse():
    """``judge_against: best``: the no-structure Pendulum's continued root fell behind the
    root itself (more PPO training made it worse), so the children, ahead of the
    continuation, must beat the parent as it stands; the spread is the continuations'
    alone, and an undone split's contexts stay with the parent, not the continuation."""
    kids = [NodeRecord("0.0", "0", 1, "ppo", n_contexts=20), NodeRecord("0.1", "0", 1, "ppo")]
    kids[1].n_contexts = 20
    ones = np.ones(50)
    runs = {
        k.node_id: ChildRuns(
            child=-200 * ones, alternatives={"0": -195 * ones, "0.c": -260 * ones}, seed=i
        )
        for i, k in enumerate(kids)
    }
    assert best_alternative(kids, runs, parent_id="0") == ("0", None)
    job = _toy(judge_against="best")
    state = _judged_split(kept=0)
    root = state.nodes["0"]
    root.members, root.judged_against = list(range(40)), "0"
    for kid in state.children("0"):
        kid.acts_with = None
    gain = PairedComparison(-5.0, 0.0, -6.0, -4.0)
    undone = SplitVerdict(kept=(), undone=("0.0", "0.1"), net_gain=gain, reason="r")
    apply_verdict(job, state, root, undone)
    assert root.split is False and root.acts_with is None  # the parent acts for its contexts
    assert state.nodes["0.c"].status == NodeStatus.DONE  # not trained on
    assert spend_row(state)["unused_continuation_env_steps"] == 600


def test_a_verdict_sends_undone_contexts_to_the_continuation_with_the_unspent_budget():
    """Partial undo: the losing child acts with the continuation, which now serves (and
    trains on) its contexts only, with that child's unspent budget; the kept child trains
    the rest of its budget. A whole undo gives the continuation every child's."""
    job = _toy(judge_against="continued", judge_at=0.25, probe_at=None, undo="partial")

    def state():
        root = NodeRecord("0", None, 0, "ppo", status=NodeStatus.DONE, n_contexts=40)
        root.members, root.split, root.env_steps = list(range(40)), True, 8000
        kids = [
            NodeRecord(f"0.{j}", "0", 1, "ppo", status=NodeStatus.DONE, n_contexts=20)
            for j in range(2)
        ]
        for j, kid in enumerate(kids):
            kid.members, kid.env_steps = list(range(20 * j, 20 * j + 20)), 2000
        cont = NodeRecord("0.c", "0", 1, "ppo", status=NodeStatus.DONE, n_contexts=40)
        cont.role, cont.members, cont.env_steps, cont.split = (
            NodeRole.CONTINUATION,
            root.members,
            4000,
            False,
        )
        return TreeState(nodes={n.node_id: n for n in (root, *kids, cont)})

    gain = PairedComparison(50.0, 1e-4, 20.0, 80.0)
    partial = state()
    verdict = SplitVerdict(kept=("0.1",), undone=("0.0",), net_gain=gain, reason="r")
    apply_verdict(job, partial, partial.nodes["0"], verdict)
    kid0, kid1, cont = (partial.nodes[i] for i in ("0.0", "0.1", "0.c"))
    assert kid0.acts_with == "0.c" and kid0.split is False and kid0.status == NodeStatus.DONE
    assert kid1.status == NodeStatus.PENDING and kid1.target_steps is None  # the rest
    assert cont.members == list(range(20)) and cont.status == NodeStatus.PENDING
    assert cont.target_steps == 6000  # 8000 - 2000 unspent by 0.0 (>= its 4000 so far)
    assert [n.node_id for n in partial.leaves()] == ["0.0", "0.1"]
    whole = state()
    undone = SplitVerdict(kept=(), undone=("0.0", "0.1"), net_gain=gain, reason="r")
    apply_verdict(job, whole, whole.nodes["0"], undone)
    assert whole.nodes["0"].acts_with == "0.c" and whole.nodes["0"].split is False
    assert whole.nodes["0.c"].members == list(range(40))
    assert whole.nodes["0.c"].target_steps == 12000  # 2 x 6000 unspent
    assert [n.node_id for n in whole.leaves()] == ["0"]


def _toy(**tree) -> JobConfig:
    """The demo toy (8k env steps per node): its best action does not depend on the context."""
    data = yaml.safe_load((JOBS / "demo-toy.yaml").read_text())
    data["tree"] = {"max_depth": 1, **tree}
    return parse_job(data)


def _sign_toy() -> JobConfig:
    """The toy with c2 = -1 or +1: the best action flips with the context (a split pays)."""
    data = yaml.safe_load((JOBS / "demo-toy.yaml").read_text())
    c2 = {
        "name": "c2",
        "kind": "effective",
        "ranges": [
            {"ids": [0, 19], "dist": "normal", "mean": -1.0, "std": 0.05},
            {"ids": [20, 39], "dist": "normal", "mean": 1.0, "std": 0.05},
        ],
    }
    data["contexts"].update(
        features=[c2],
        groups=[{"ids": [0, 19], "label": "neg"}, {"ids": [20, 39], "label": "pos"}],
    )
    data["training"]["env_steps"] = 4000
    # The paper's children: at 4k env steps a node trains in few iterations, and children
    # continued from the root play episode for episode as its continuation does at the probe
    # (1k env steps on; a difference of exactly 0), so the probed default undoes the split.
    data["tree"] = {"max_depth": 1, "init": "scratch", "probe_at": None}
    return parse_job(data)


def test_a_split_that_does_not_pay_is_undone_and_the_alternative_serves(ray_local, tmp_path):
    """The matched tree on the toy (no split can pay): the paper's children train their whole
    budget from scratch, unprobed, and are judged against the parent continued for as many
    env steps (or the parent as it stands where significantly ahead of it); the split is
    undone and that one serves the root's contexts."""
    run_dir = str(tmp_path / "toy")
    outcome = run_job(_toy(init="scratch", probe_at=None), run_dir)
    state = TreeStore(run_dir).read_tree()
    root, kids = state.nodes["0"], [state.nodes["0.0"], state.nodes["0.1"]]
    cont = state.nodes["0.c"]
    assert root.split is False and root.split_verdict == Verdict.UNDONE
    assert root.decision().startswith("split undone")
    assert "root is always a candidate" in root.split_reason  # the original decision is kept
    assert root.k == 2  # the partition it had stays recorded
    for kid in kids:
        assert kid.status == NodeStatus.PRUNED and kid.checkpoint is not None
        assert kid.vs_parent_p is not None and kid.vs_parent_low <= kid.vs_parent_high
        assert not (kid.vs_parent > 0 and kid.vs_parent_p < 0.05)
    assert [n.node_id for n in state.leaves()] == ["0"]
    assert cont.role == NodeRole.CONTINUATION
    assert cont.env_steps == pytest.approx(sum(k.env_steps for k in kids), rel=0.1)
    assert outcome.leaves == 1
    assert outcome.env_steps == sum(n.env_steps for n in [root, *kids, cont])
    assert root.judged_against in ("0", "0.c") and "the parent as it stands" in root.verdict_reason
    actor = state.nodes[root.judged_against]
    assert root.acts_with == (None if actor is root else "0.c")
    composite = CompositePolicy.load(run_dir)
    contexts = TreeStore(run_dir).read_contexts()
    assert set(composite.router.route_set(contexts).tolist()) == {"0"}
    assert composite.acting["0"] == actor.checkpoint
    text = render_tree(run_dir)
    assert "pruned" in text and "2 pruned" in text
    # a rerun finds nothing to do and keeps the pruned split
    again = run_job(_toy(init="scratch", probe_at=None), run_dir)
    assert again.leaves == 1
    assert TreeStore(run_dir).read_tree().nodes["0.0"].status == NodeStatus.PRUNED


@pytest.mark.slow
def test_prune_off_keeps_the_same_split(ray_local, tmp_path):
    run_dir = str(tmp_path / "toy")
    run_job(_toy(prune=False), run_dir)
    state = TreeStore(run_dir).read_tree()
    assert state.nodes["0"].split and len(state.leaves()) == 2
    assert all(n.vs_parent is None for n in state.nodes.values())  # nothing was judged


def test_a_split_that_pays_is_kept(ray_local, tmp_path):
    run_dir = str(tmp_path / "sign")
    run_job(_sign_toy(), run_dir)
    state = TreeStore(run_dir).read_tree()
    assert state.nodes["0"].split is True
    kids = [state.nodes["0.0"], state.nodes["0.1"]]
    assert all(k.status == NodeStatus.DONE for k in kids)
    assert any(k.vs_parent > 0 and k.vs_parent_p < 0.05 for k in kids)
    routes = CompositePolicy.load(run_dir).router.route_set(TreeStore(run_dir).read_contexts())
    assert set(routes.tolist()) == {"0.0", "0.1"}


@pytest.mark.slow
def test_no_structure_leaves_the_root_a_leaf(ray_local, tmp_path):
    """At the job's own budget (100k env steps per node): the structure rule splits the g
    continuum (silhouette about 0.65), and the paper's rule undoes the split."""
    paper = [f"tree.{key}={value}" for key, value in PAPER_VERDICT.items()]
    job = load_job(JOBS / "no-structure-pendulum.yaml", overrides=paper)
    run_dir = str(tmp_path / "flat")
    outcome = run_job(job, run_dir)
    state = TreeStore(run_dir).read_tree()
    assert outcome.leaves == 1 and [n.node_id for n in state.leaves()] == ["0"]
    assert state.nodes["0"].split is False
    routes = CompositePolicy.load(run_dir).router.route_set(TreeStore(run_dir).read_contexts())
    assert np.all(routes == "0")


@pytest.mark.slow
def test_no_structure_the_matched_tree_needs_the_better_alternative(ray_local, tmp_path):
    """The no-structure Pendulum at its own budget under the default tree: the paper's
    scratch children judged after their whole budget. Against the continued root alone
    (``judge_against: continued``) the split was kept on an AMD EPYC (children +66.1 and
    +36.7, net +51.3 [+41.6, +61.1]): the root got worse with more PPO training (training
    return -197 at 100k env steps, about -270 by 300k). Judged against the root as it stands
    where it is significantly ahead of its continuation (``best``, the default; here it is,
    by far), it is undone."""
    data = yaml.safe_load((JOBS / "no-structure-pendulum.yaml").read_text())
    assert TreeConfig(**data["tree"]).judge_against == "best"
    run_dir = str(tmp_path / "best")
    outcome, state, _ = _undone_split(data, run_dir)
    root = state.nodes["0"]
    assert outcome.leaves == 1 and root.judged_against in ("0", "0.c")
    assert "the parent as it stands" in root.verdict_reason
    routes = CompositePolicy.load(run_dir).router.route_set(TreeStore(run_dir).read_contexts())
    assert np.all(routes == "0")


def test_early_judgement_stops_useless_children_and_the_continued_parent_trains_the_rest(
    ray_local, tmp_path
):
    """The toy (no split can pay), children judged after a quarter of their budget against
    the parent continued for their env steps: the split is proposed, then undone; the
    children stop at a quarter, and the continuation trains what they did not spend, so the
    tree costs what the paper's (full-budget children) would, and the root's contexts are
    served by the continued parent."""
    job = _toy(
        judge_against="continued",
        judge_at=0.25,
        probe_at=None,
        undo="partial",
        init="parent",
        continuations=2,
    )
    run_dir = str(tmp_path / "early")
    outcome = run_job(job, run_dir)
    state = TreeStore(run_dir).read_tree()
    root, other = state.nodes["0"], state.nodes["0.c2"]
    assert root.judged_against in ("0.c", "0.c2") and root.continuation_spread >= 0
    cont = state.nodes[root.judged_against]  # the better continuation acts and trains on
    assert other.seed == job.training.seed + 100_000 and state.nodes["0.c"].seed is None
    assert other.role == NodeRole.CONTINUATION and other.env_steps > 0
    assert "best of 2 continuations" in root.verdict_reason
    kids = [n for n in state.nodes.values() if n.parent_id == "0" and n.role == NodeRole.CLUSTER]
    assert root.k == 2 and len(kids) == 2  # a split was proposed
    assert root.split is False and root.split_verdict == Verdict.UNDONE
    assert root.decision().startswith("split undone")
    assert root.acts_with == "0.c" and root.net_gain is not None
    budget = 8000
    for kid in kids:
        assert kid.status == NodeStatus.PRUNED
        assert kid.judged_steps == kid.env_steps and kid.env_steps < budget / 2
    spent = sum(k.env_steps for k in kids)
    assert cont.role == NodeRole.CONTINUATION and cont.status == NodeStatus.DONE
    assert cont.members == root.members
    assert cont.env_steps >= 2 * budget - spent  # the children's unspent steps
    assert cont.env_steps < 2 * budget  # ... and no more than a step of training over
    loser = state.nodes[({"0.c", "0.c2"} - {cont.node_id}).pop()]
    assert loser.env_steps < budget  # judged, not trained on
    assert outcome.env_steps == root.env_steps + spent + cont.env_steps + loser.env_steps
    assert spend_row(state)["unused_continuation_env_steps"] == loser.env_steps
    assert f"against {cont.node_id}, the best continuation" in prune_summary(state)
    composite = CompositePolicy.load(run_dir)
    contexts = TreeStore(run_dir).read_contexts()
    assert set(composite.router.route_set(contexts).tolist()) == {"0"}
    assert composite.acting["0"] == cont.checkpoint
    assert "continuation of 0" in render_tree(run_dir)


def _undone_split(data: dict, run_dir: str):
    """Run the job ``data`` and check that its root's split was proposed, then undone;
    returns the run's outcome, its stored tree and the root's (pruned) children."""
    outcome = run_job(parse_job(data), run_dir)
    state = TreeStore(run_dir).read_tree()
    root = state.nodes["0"]
    kids = [n for n in state.nodes.values() if n.parent_id == "0" and n.role == NodeRole.CLUSTER]
    assert root.k is not None and len(kids) == root.k >= 2  # a split was proposed ...
    assert root.split is False and all(k.status == NodeStatus.PRUNED for k in kids)  # undone
    return outcome, state, kids


def test_no_structure_while_the_root_still_learns_the_continued_parent_undoes_the_split(
    ray_local, tmp_path
):
    """The issue's case: no structure that matters (g in a narrow band, a two-mode dummy),
    the paper's split rule, equal budgets of 40k env steps, the root still learning. Against
    the parent as it stands, children retrained on subsets win by training alone; against
    the parent continued for their env steps (the better of two continuations, their spread
    the margin) they do not, and the proposed split is undone after a quarter of the
    children's budget. One continuation is not enough: a child's lead over it can be
    retraining luck (seed 0 on an AMD EPYC: +31.1 [+8.34, +55.9], kept; the next test)."""
    data = yaml.safe_load((JOBS / "no-structure-pendulum.yaml").read_text())
    data["training"]["env_steps"] = 40_000
    data["tree"] = {
        "rule": "paper",
        "max_depth": 1,
        "init": "parent",
        "judge_against": "continued",
        "judge_at": 0.25,
        "probe_at": None,
        "undo": "partial",
        "net_gain_test": "interval",
        "continuations": 2,
        "noise_margin": "spread",
    }
    outcome, state, kids = _undone_split(data, str(tmp_path / "learning"))
    root = state.nodes["0"]
    assert all(k.env_steps <= 0.25 * 40_000 + 4000 for k in kids)  # stopped at a quarter
    assert root.acts_with == root.judged_against and outcome.leaves == 1
    cont = state.nodes[root.acts_with]
    assert cont.env_steps >= sum(40_000 - k.env_steps for k in kids)


@pytest.mark.slow
def test_no_structure_two_continuations_show_the_gain_is_retraining_luck(ray_local, tmp_path):
    """The no-structure Pendulum at its own budget under the earned tree (children continued
    from the root, judged at half their budget, pooled net gain by its interval): the
    children's net gain over the better of two continuations is significant (the split pays
    without a margin), but the two continuations, the same start and env steps with other
    seeds, differ by about as much; with the spread as the margin the split is undone, and
    the better continuation serves every context."""
    data = yaml.safe_load((JOBS / "no-structure-pendulum.yaml").read_text())
    data["tree"] |= {
        "init": "continue",
        "judge_against": "continued",
        "judge_at": 0.5,
        "undo": "partial",
        "net_gain_test": "interval",
        "keep_child": "ahead",
        "continuations": 2,
        "noise_margin": "spread",
    }
    run_dir = str(tmp_path / "luck")
    outcome, state, _ = _undone_split(data, run_dir)
    root = state.nodes["0"]
    assert root.net_gain_low > 0  # ... though its interval alone would have kept it
    assert root.continuation_spread >= root.net_gain_low
    assert "beyond the continuations' spread" in root.verdict_reason
    assert root.acts_with == root.judged_against and outcome.leaves == 1
    routes = CompositePolicy.load(run_dir).router.route_set(TreeStore(run_dir).read_contexts())
    assert np.all(routes == "0")


def test_the_report_writes_a_net_gain_bound_at_zero_as_zero():
    """The report's net-gain line gives a bound at exactly 0 as 0: "+0" reads as above it."""
    state = TreeState()
    root = NodeRecord("0", None, 0, "ppo", "done", 100, env_steps=10)
    root.net_gain, root.net_gain_low, root.net_gain_high = 1.03, 0.0, 2.61
    state.nodes["0"] = root
    kid = NodeRecord("0.0", "0", 1, "ppo", "done", 50, env_steps=5, vs_parent=4.13)
    kid.vs_parent_low, kid.vs_parent_high, kid.vs_parent_p = 0.0, 10.4, 0.16
    state.nodes["0.0"] = kid
    assert "0: +1.03 [0, +2.61]." in prune_summary(state)
