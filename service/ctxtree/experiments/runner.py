"""A comparison of methods (the paper's Section V) for every algorithm and seed of one job.

Each (algorithm, seed) pair is a *cell*: Algorithm 1's tree and the baselines as the trials
of one Tune experiment (the baselines on the CPUs the tree leaves idle, each as soon as what
it starts from exists: :mod:`ctxtree.experiments.baseline_trials`; base_fair gets the tree's
total env steps), then both evaluation protocols, one Ray task per method. An experiment
run directory holds:

- ``job.json``, ``contexts.parquet`` (and ``held_out.parquet``, ``interpolation.parquet``,
  ``extrapolation.parquet`` when evaluated): the job and its contexts;
- ``cells/<algorithm>-seed<s>/algo1/``: the tree (``ctxtree tree``/``status``/``serve`` work
  on it), ``.../baselines/``: the baseline policies as a flat run directory (their trials'
  checkpoints are in the tree's experiment, ``algo1/tune/tree``);
- ``cells/<cell>/episodes.parquet``: every evaluation episode (method, protocol, split,
  policy, context, group, seed, return); ``clusters.parquet``: which policy owns which
  context; ``methods.parquet``: env steps and wall time per method.

A cell's tables are written when it is done; a rerun skips finished cells and resumes the
training of an interrupted one. ``ctxtree report`` turns the tables into the paper's tables.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import get_args

import pyarrow as pa
import ray

from ctxtree.config import ConfigError, JobConfig
from ctxtree.config.checks import check_tree
from ctxtree.config.experiment import ExperimentConfig, Method
from ctxtree.envs.contexts import ContextSet, sample_contexts
from ctxtree.envs.effects import check_effects
from ctxtree.experiments.baseline_trials import BaselineTrials
from ctxtree.experiments.baselines import train_baselines
from ctxtree.experiments.generalisation import SHIFTS, shifted_contexts
from ctxtree.experiments.methods import expand
from ctxtree.experiments.protocols import EvalRequest, EvalResult, evaluate_method
from ctxtree.ray_session import on_this_node, start_ray
from ctxtree.run_dir import CELL_TABLES, RunDir
from ctxtree.training.algorithm import check_algorithm_config
from ctxtree.training.resources import require_cluster_fits
from ctxtree.training.rollout import paired_episode_set
from ctxtree.tree.driver import run_job
from ctxtree.tree.node import NodeStatus
from ctxtree.tree.progress import log
from ctxtree.tree.store import TreeStore


@dataclass(frozen=True)
class Cell:
    """One (algorithm, training seed) pair of an experiment."""

    algorithm: str
    seed: int

    @property
    def name(self) -> str:
        return f"{self.algorithm}-seed{self.seed}"


@dataclass(frozen=True)
class ExperimentOutcome:
    """How an experiment ended."""

    run_dir: str
    cells: list[str]
    failed: list[str]

    @property
    def ok(self) -> bool:
        return not self.failed


def experiment_of(job: JobConfig) -> ExperimentConfig:
    """The job's ``experiment`` section.

    Raises:
        ConfigError: the job has none (it is a tree job, run by ``ctxtree run`` as such).
    """
    if job.experiment is None:
        raise ConfigError("experiment", None, "the job has no experiment section")
    return job.experiment


def methods_of(job: JobConfig) -> list[str]:
    """The method names the job compares: its families (all by default; oracle only with
    groups), each baseline once per ``experiment.baseline_architecture``."""
    exp = experiment_of(job)
    families: list[Method] = exp.methods or [
        m for m in get_args(Method) if m != "oracle" or job.contexts.groups
    ]
    return expand(list(families), list(exp.baseline_architecture))


def cells_of(job: JobConfig) -> list[Cell]:
    exp = experiment_of(job)
    algorithms = exp.algorithms or [job.training.algorithm]
    seeds = exp.seeds or [job.training.seed]
    return [Cell(a, s) for a in algorithms for s in seeds]


def cell_job(job: JobConfig, cell: Cell) -> JobConfig:
    """The job one cell trains: the experiment's job with that algorithm and seed."""
    training = job.training.model_copy(update={"algorithm": cell.algorithm, "seed": cell.seed})
    return JobConfig.model_validate(
        {**job.model_dump(by_alias=True), "training": training.model_dump(by_alias=True)}
    )


def held_out_contexts(job: JobConfig) -> ContextSet:
    """A fresh sample from the job's context distribution (same ids, groups, features)."""
    seed = experiment_of(job).held_out_seed
    seed = job.contexts.seed + 1 if seed is None else seed
    return sample_contexts(job.contexts.model_copy(update={"seed": seed}))


def run_experiment(job: JobConfig, run_dir: str, *, address: str | None = None):
    """Run (or resume) every cell of ``job``'s experiment into ``run_dir``.

    Raises:
        ConfigError: before anything trains, for settings a cell cannot meet.
    """
    check_tree(job)
    contexts = sample_contexts(job.contexts)
    check_effects(job, contexts)
    cells = cells_of(job)
    for cell in cells:
        check_algorithm_config(cell_job(job, cell), contexts)
    splits = {"train": contexts}
    exp = experiment_of(job)
    if exp.held_out:
        splits["held_out"] = held_out_contexts(job)
    if exp.generalisation:
        for shift in SHIFTS:
            splits[shift] = shifted_contexts(
                job, contexts, shift=shift, seed=exp.eval_seed, margin=exp.extrapolation_margin
            )
    run = RunDir(run_dir)
    store = TreeStore(run)

    def start() -> None:
        store.write_contexts(contexts, job.name)
        for name, split in splits.items():
            if name != "train":
                run.write_table(f"{name}.parquet", split.to_arrow())

    run.bind(job, start=start)
    start_ray(address)
    require_cluster_fits(job, contexts, ray.cluster_resources())
    failed = []
    for i, cell in enumerate(cells):
        log(f"cell {i + 1}/{len(cells)}: {cell.name}")
        if not _run_cell(job, cell, splits, run.cell(cell.name)):
            failed.append(cell.name)
    return ExperimentOutcome(run.uri, [c.name for c in cells], failed)


def _run_cell(job: JobConfig, cell: Cell, splits: dict[str, ContextSet], out: RunDir) -> bool:
    """Train and evaluate one cell; False when a policy failed to train."""
    if all(out.exists(t) for t in CELL_TABLES):
        log(f"{cell.name}: done before, skipped")
        return True
    cell_dir = out.uri
    cj, methods = cell_job(job, cell), methods_of(job)
    baselines = [m for m in methods if m != "algo1"]
    dirs = {m: f"{cell_dir}/baselines" for m in baselines}
    if "algo1" in methods:
        dirs["algo1"] = f"{cell_dir}/algo1"
        side = None
        if baselines:  # trained in the tree's experiment, on the CPUs the tree leaves idle
            side = BaselineTrials(
                job=cj,
                contexts=splits["train"],
                run_dir=dirs[baselines[0]],
                methods=baselines,
                tree_dir=dirs["algo1"],
            )
        if not run_job(cj, dirs["algo1"], side=side).ok or not _all_done(side):
            return False
    elif baselines:
        state = train_baselines(
            job=cj, contexts=splits["train"], run_dir=dirs[baselines[0]], methods=baselines
        )
        if any(n.status != NodeStatus.DONE for n in state.nodes.values()):
            return False
    results = _evaluate(job, dirs, splits)
    write_cell(out, cell, results)
    return True


def _all_done(side: BaselineTrials | None) -> bool:
    """Every baseline trained beside the tree is done (none failed)."""
    return side is None or all(n.status == NodeStatus.DONE for n in side.state.nodes.values())


def _evaluate(job: JobConfig, dirs: dict[str, str], splits: dict[str, ContextSet]):
    """Both protocols for every method, one Ray task (1 CPU) per method on this node."""
    import ray

    exp = experiment_of(job)
    task = on_this_node(evaluate_method)
    requests = [eval_request(job, method=m, run_dir=d, splits=splits) for m, d in dirs.items()]
    log(f"evaluating {', '.join(dirs)} ({exp.episodes} paired episodes, n_mc {exp.n_mc})")
    return ray.get([task.remote(r) for r in requests])


def eval_request(
    job: JobConfig, *, method: str, run_dir: str, splits: dict[str, ContextSet]
) -> EvalRequest:
    """What evaluating one method of a cell plays: the experiment's common episode sets."""
    exp = experiment_of(job)
    return EvalRequest(
        method=method,
        run_dir=run_dir,
        family=job.env.family,
        max_episode_steps=job.env.max_episode_steps,
        splits={name: c.to_payload() for name, c in splits.items()},
        paired={
            name: paired_episode_set(c.ids, c.groups, episodes=exp.episodes, seed=exp.eval_seed)
            for name, c in splits.items()
        },
        n_mc=exp.n_mc,
        seed=exp.eval_seed,
    )


def stored_splits(run: RunDir) -> dict[str, ContextSet]:
    """The context sets an experiment run directory evaluated on (``train`` first)."""
    splits = {"train": TreeStore(run).read_contexts()}
    for name in ("held_out", *SHIFTS):
        if run.exists(f"{name}.parquet"):
            splits[name] = ContextSet.from_arrow(run.read_table(f"{name}.parquet"))
    return splits


def write_cell(
    out: RunDir, cell: Cell, results: list[EvalResult], *, kept: RunDir | None = None
) -> None:
    """A cell's tables from its methods' results; ``kept``: a stored cell whose rows of the
    methods not among ``results`` are kept as they are."""
    tag = {"algorithm": cell.algorithm, "seed": cell.seed}
    ours = {r.method for r in results}
    tables = {
        "episodes": [{**tag, "method": r.method, **row} for r in results for row in r.episodes],
        "clusters": [{**tag, "method": r.method, **row} for r in results for row in r.clusters],
        "methods": [
            {**tag, "method": r.method, "env_steps": r.env_steps, "wall_s": r.wall_s}
            for r in results
        ],
    }
    if kept is not None:
        for name, rows in tables.items():
            stored = kept.read_table(f"{name}.parquet").to_pylist()
            tables[name] = [r for r in stored if r["method"] not in ours] + rows
    # methods.parquet last: its presence marks the cell as done
    for name in ("episodes", "clusters", "methods"):
        out.write_table(f"{name}.parquet", pa.Table.from_pylist(tables[name]))
