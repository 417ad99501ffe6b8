"""Judge the stored trees' splits again against another alternative, without training.

    python scripts/rejudge.py runs/results/transformation-pendulum-matched --judge-against best

For each cell's tree (``cells/*/algo1``) and each split it judged, the children and the
alternatives ``tree.judge_against`` names (the parent as it stands, its continuations) play
the split's own seeded paired episode sets, and the verdict is computed again under the
job's tree settings with ``judge_against`` replaced. The checkpoints are the stored ones, so
this replays a split judged after its children's whole budget (``judge_at: 1``) exactly.
Prints a line per split: the alternative the run judged against and its verdict, then the
alternative chosen now and the verdict it gives.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import NamedTuple, get_args

from ctxtree.config.tree import TreeConfig
from ctxtree.run_dir import RunDir
from ctxtree.tree.node import NodeRole
from ctxtree.tree.prune import (
    SplitVerdict,
    alternatives_of,
    child_test,
    judge_runs,
    play_child_test,
)
from ctxtree.tree.store import TreeStore


class Rejudged(NamedTuple):
    """One stored split judged again."""

    node_id: str
    was_against: str
    was: str
    """The stored verdict (kept or undone)."""
    now_against: str
    verdict: SplitVerdict


def rejudge_tree(tree_dir: Path, judge_against: str) -> list[Rejudged]:
    """Every judged split of the tree stored in ``tree_dir``, judged again."""
    job = RunDir(str(tree_dir)).read_job()
    tree = job.tree.model_copy(update={"judge_against": judge_against})
    job = job.model_copy(update={"tree": tree})
    store = TreeStore(str(tree_dir))
    state, contexts = store.read_tree(), store.read_contexts()
    out = []
    for parent in sorted(state.nodes.values(), key=lambda n: n.node_id):
        if parent.judged_against is None:
            continue
        kids = sorted(  # pruned ones too (an undone split's children are), not continuations
            (
                n
                for n in state.nodes.values()
                if n.parent_id == parent.node_id and n.role == NodeRole.CLUSTER
            ),
            key=lambda n: n.node_id,
        )
        others = alternatives_of(job, parent, state)
        runs = {k.node_id: play_child_test(child_test(job, contexts, k, others)) for k in kids}
        judged = judge_runs(job, parent.node_id, kids, runs)
        was = parent.split_verdict.value if parent.split_verdict else "-"
        out.append(
            Rejudged(
                parent.node_id, parent.judged_against, was, judged.choice.node_id, judged.verdict
            )
        )
    return out


def tree_dirs(run: Path) -> list[Path]:
    """A tree's own directory, or an experiment's trees (``cells/*/algo1``)."""
    return [run] if (run / "nodes.parquet").exists() else sorted(run.glob("cells/*/algo1"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="experiment run directories")
    choices = get_args(TreeConfig.model_fields["judge_against"].annotation)
    parser.add_argument("--judge-against", choices=choices, default="best")
    args = parser.parse_args(argv)
    for run in args.runs:
        for tree_dir in tree_dirs(run):
            for r in rejudge_tree(tree_dir, args.judge_against):
                print(
                    f"{run.name} {tree_dir.parent.name} {r.node_id}: was against "
                    f"{r.was_against}, {r.was}; now against {r.now_against}: "
                    f"{r.verdict.summary()}",
                    flush=True,
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
