"""Judge the stored trees' splits again against another alternative, without training.

    python scripts/rejudge.py runs/results/transformation-pendulum-matched --judge-against best
    python scripts/rejudge.py runs/results/dummy-acrobot-matched --judge-against best \\
        --out runs/results/dummy-acrobot-best

For each cell's tree (``cells/*/algo1``) and each split it judged, the children and the
alternatives ``tree.judge_against`` names (the parent as it stands, its continuations) play
the split's own seeded paired episode sets, and the verdict is computed again under the
job's tree settings with ``judge_against`` replaced. The checkpoints are the stored ones, so
this replays a split judged after its children's whole budget (``judge_at: 1``) exactly.
Prints a line per split: the alternative the run judged against and its verdict, then the
alternative chosen now and the verdict it gives.

With ``--out``, an experiment's trees are stored again with the new verdicts applied (a new
experiment run directory; the checkpoints stay where they are) and Algorithm 1's composite is
evaluated again on the experiment's own episode sets; the other methods' rows are kept as
stored. ``ctxtree report OUT`` then reports the tree as a run judged that way would have: its
children and continuations trained the same. Env steps stay those the run spent (so the fair
base keeps its budget), children dropped with an undone split included. A split that keeps a
child the run undid cannot be replayed (that child's own split was never proposed), nor a
tree judged before its children's whole budget (kept children would have trained on): both
are refused, naming the split.
"""

from __future__ import annotations

import argparse
import shutil
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple, get_args

from ctxtree.config import JobConfig
from ctxtree.config.tree import TreeConfig
from ctxtree.envs.contexts import ContextSet
from ctxtree.experiments.protocols import evaluate_method
from ctxtree.experiments.runner import Cell, eval_request, stored_splits, write_cell
from ctxtree.run_dir import PROVENANCE_FILE, RunDir
from ctxtree.tree.node import NodeRecord, NodeRole, NodeStatus
from ctxtree.tree.prune import alternatives_of, child_test, play_child_test, record_judgement
from ctxtree.tree.store import TreeState, TreeStore
from ctxtree.tree.verdict import SplitJudgement, SplitVerdict, judge_runs


class NotReplayable(ValueError):
    """A verdict the stored checkpoints cannot replay (see the module doc)."""


class Rejudged(NamedTuple):
    """One stored split judged again."""

    tree: str
    """The experiment cell (``ppo-seed0``), or the tree's directory name."""
    node_id: str
    was_against: str
    was: str
    """The stored verdict (kept or undone)."""
    now_against: str
    verdict: SplitVerdict


class RejudgedTree(NamedTuple):
    """A stored tree judged again: its job (``judge_against`` replaced), its nodes with the
    new verdicts applied, and one record per split judged."""

    job: JobConfig
    state: TreeState
    splits: list[Rejudged]


def judged_as(job: JobConfig, judge_against: str) -> JobConfig:
    """``job`` with its splits judged against ``judge_against``."""
    tree = job.tree.model_copy(update={"judge_against": judge_against})
    return job.model_copy(update={"tree": tree})


def rejudge_tree(tree_dir: Path, judge_against: str) -> RejudgedTree:
    """Every judged split of the tree stored in ``tree_dir``, judged again top-down; a split
    below one undone now is not judged (its nodes leave the tree)."""
    job = judged_as(RunDir(str(tree_dir)).read_job(), judge_against)
    store = TreeStore(str(tree_dir))
    state, contexts = store.read_tree(), store.read_contexts()
    name = tree_dir.parent.name if tree_dir.name == "algo1" else tree_dir.name
    out = []
    for parent in sorted(state.nodes.values(), key=lambda n: (n.depth, n.node_id)):
        parent = state.nodes[parent.node_id]  # the record as the splits above left it
        if parent.judged_against is None or parent.status == NodeStatus.PRUNED:
            continue
        kids = cluster_children(state, parent.node_id)
        others = alternatives_of(job, parent, state)
        runs = {k.node_id: play_child_test(child_test(job, contexts, k, others)) for k in kids}
        judged = judge_runs(job, parent.node_id, kids, runs)
        was = parent.split_verdict.value if parent.split_verdict else "-"
        out.append(
            Rejudged(
                name,
                parent.node_id,
                parent.judged_against,
                was,
                judged.choice.node_id,
                judged.verdict,
            )
        )
        replay_verdict(job, state, parent, judged)
    return RejudgedTree(job, state, out)


def cluster_children(state: TreeState, node_id: str) -> list[NodeRecord]:
    """A split's children, pruned ones too (an undone split's children are), not its
    continuations."""
    kids = state.nodes.values()
    ours = (n for n in kids if n.parent_id == node_id and n.role == NodeRole.CLUSTER)
    return sorted(ours, key=lambda n: n.node_id)


def replay_verdict(
    job: JobConfig, state: TreeState, parent: NodeRecord, judged: SplitJudgement
) -> None:
    """Apply a split's new judgement to the stored tree: the split is put back as it stood
    before its verdict (children trained, continuations on the parent's contexts) and
    judged as the tree judges; nodes below a child that leaves the tree leave it too.

    Raises:
        NotReplayable: the tree judged before its children's whole budget, or the new
            verdict keeps a child the run undid.
    """
    if job.tree.judge_at < 1:
        raise NotReplayable(
            f"tree.judge_at {job.tree.judge_at}: children judged early would train on"
        )
    kids = cluster_children(state, parent.node_id)
    kept_before = {k.node_id for k in kids if k.status != NodeStatus.PRUNED and not k.acts_with}
    newly_kept = sorted(set(judged.verdict.kept) - kept_before)
    if newly_kept:
        raise NotReplayable(
            f"node {parent.node_id}: child(ren) {', '.join(newly_kept)} kept now were undone "
            "in the run, so their own splits were never proposed"
        )
    parent.split, parent.acts_with = True, None
    for kid in kids:  # the split's nodes as they stood when its children had trained
        state.nodes[kid.node_id] = replace(kid, status=NodeStatus.DONE, acts_with=None)
    for continuation in state.continuations(parent.node_id):
        continuation.members, continuation.n_contexts = list(parent.members), parent.n_contexts
    record_judgement(job, state, parent, judged)
    _leave_below_leaves(state)


def _leave_below_leaves(state: TreeState) -> None:
    """Nodes whose parent left the tree, or whose parent is a leaf now (undone), leave it
    (pruned: their env steps stay spent)."""
    changed = True
    while changed:
        changed = False
        for node in list(state.nodes.values()):
            parent = state.nodes.get(node.parent_id) if node.parent_id else None
            if parent is None or node.status == NodeStatus.PRUNED:
                continue
            below_leaf = node.role == NodeRole.CLUSTER and not parent.split
            if parent.status == NodeStatus.PRUNED or below_leaf:
                state.nodes[node.node_id] = replace(node, status=NodeStatus.PRUNED)
                changed = True


def tree_dirs(run: Path) -> list[Path]:
    """A tree's own directory, or an experiment's trees (``cells/*/algo1``)."""
    return [run] if (run / "nodes.parquet").exists() else sorted(run.glob("cells/*/algo1"))


def write_experiment(run: Path, out: Path, judge_against: str) -> list[Rejudged]:
    """``run``'s finished cells into the new experiment directory ``out``, each tree judged
    again and Algorithm 1 evaluated again (see the module doc)."""
    if out.exists():
        raise SystemExit(f"{out}: exists; write a rejudged experiment into a new directory")
    stored = RunDir(str(run))
    job = judged_as(stored.read_job(), judge_against)
    splits = stored_splits(stored)
    target = RunDir(str(out))

    def start() -> None:
        for item in run.iterdir():
            if item.suffix == ".parquet":
                shutil.copy2(item, out / item.name)

    out.mkdir(parents=True)
    target.bind(job, start=start)
    shutil.copy2(run / PROVENANCE_FILE, out / PROVENANCE_FILE)  # where it was trained
    records = []
    for name in (c for c in stored.cell_names() if stored.cell_done(c)):
        records += _write_cell(job, stored.cell(name), target.cell(name), splits=splits)
    return records


def _write_cell(
    job: JobConfig, cell: RunDir, out: RunDir, *, splits: dict[str, ContextSet]
) -> list[Rejudged]:
    """One cell judged again: its tree stored anew, the baselines' tables copied, Algorithm
    1 evaluated again on ``job``'s episode sets, the cell's tables written."""
    src, dst = Path(cell.uri), Path(out.uri)
    rejudged = rejudge_tree(src / "algo1", job.tree.judge_against)
    contexts = TreeStore(str(src / "algo1")).read_contexts()
    TreeStore(str(dst / "algo1")).start_or_resume(rejudged.job, contexts, rejudged.state)
    shutil.copy2(src / "algo1" / PROVENANCE_FILE, dst / "algo1" / PROVENANCE_FILE)
    if (src / "baselines").exists():
        shutil.copytree(src / "baselines", dst / "baselines", ignore=shutil.ignore_patterns("tune"))
    row = cell.read_table("methods.parquet").to_pylist()[0]
    request = eval_request(job, method="algo1", run_dir=str(dst / "algo1"), splits=splits)
    write_cell(out, Cell(row["algorithm"], row["seed"]), [evaluate_method(request)], kept=cell)
    return rejudged.splits


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="experiment run directories")
    choices = get_args(TreeConfig.model_fields["judge_against"].annotation)
    parser.add_argument("--judge-against", choices=choices, default="best")
    parser.add_argument(
        "--out", type=Path, help="store and evaluate the rejudged experiment here (one run)"
    )
    args = parser.parse_args(argv)
    if args.out is not None and len(args.runs) != 1:
        parser.error("--out takes one experiment run directory")
    for run in args.runs:
        if args.out is not None:
            records = write_experiment(run, args.out, args.judge_against)
        else:
            records = [
                r for d in tree_dirs(run) for r in rejudge_tree(d, args.judge_against).splits
            ]
        for r in records:
            print(
                f"{run.name} {r.tree} {r.node_id}: was against {r.was_against}, {r.was}; now "
                f"against {r.now_against}: {r.verdict.summary()}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
