"""The ``ctxtree`` command: validate, contexts, train, run, report, tree, status, serve.

Exit codes: 0 done, 1 the job failed (everything it produced is stored), 2 bad input (nothing
started). Results go to stdout; logs and errors go to stderr.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import sys
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from ctxtree.config import ConfigError
from ctxtree.console import configure

if TYPE_CHECKING:
    from ctxtree.config import JobConfig

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
EXIT_UNAVAILABLE = 75
"""The run's storage could not be reached (sysexits' EX_TEMPFAIL): rerun later."""


def _cmd_validate(args: argparse.Namespace) -> int:
    from ctxtree.config.checks import check_tree
    from ctxtree.job import load_job

    job = load_job(args.job, overrides=args.set)
    check_tree(job)
    # RLlib's own check of the resolved config comes after the schema: a refusal above
    # does not pay for importing Ray, RLlib and torch (seconds)
    from ctxtree.envs.contexts import sample_contexts
    from ctxtree.envs.effects import check_effects
    from ctxtree.summary import job_summary
    from ctxtree.training.algorithm import check_algorithm_config
    from ctxtree.training.resources import resources_line

    contexts = sample_contexts(job.contexts)
    effects = check_effects(job, contexts)
    check_algorithm_config(job, contexts)
    print(job_summary(job))
    print(f"resources  {resources_line(job, contexts)}")
    print("effects    (each driven parameter, low vs high, same seeds and actions)")
    for effect in effects:
        accepted = effect.param in job.contexts.accept_no_effect
        print(f"  {effect.line()}{' (accepted: contexts.accept_no_effect)' if accepted else ''}")
    return EXIT_OK


def _cmd_contexts(args: argparse.Namespace) -> int:
    from ctxtree.envs.contexts import sample_contexts
    from ctxtree.job import load_job
    from ctxtree.run_dir import write_parquet

    job = load_job(args.job)
    contexts = sample_contexts(job.contexts)
    try:
        write_parquet(args.out, contexts.to_arrow(metadata={"ctxtree.job": job.name}))
    except OSError as err:
        raise ConfigError("--out", args.out, f"cannot write: {err.strerror or err}") from None
    print(f"wrote {len(contexts)} contexts of job {job.name} to {args.out}")
    return EXIT_OK


def _cmd_train(args: argparse.Namespace) -> int:
    from ctxtree.job import load_job
    from ctxtree.training.single_policy import TrainRequest, train_single_policy

    _check_train_args(args)
    job = load_job(args.job)
    request = TrainRequest(
        job=job,
        out=args.out,
        algorithm=args.algorithm,
        architecture=args.architecture,
        env_steps=args.env_steps,
        eval_episodes=args.eval_episodes,
        address=args.address,
    )
    summary = train_single_policy(request)
    print(summary.table())
    return EXIT_OK


def _check_train_args(args: argparse.Namespace) -> None:
    """Refuse ``train``'s bad options before anything is trained."""
    from pathlib import Path

    from ctxtree.config.base import MAX_ENV_STEPS

    if Path(args.out).exists() and not Path(args.out).is_dir():
        raise ConfigError("--out", args.out, "exists and is not a directory")
    if args.env_steps is not None and not 1 <= args.env_steps <= MAX_ENV_STEPS:
        raise ConfigError("--env-steps", args.env_steps, f"must be in 1..{MAX_ENV_STEPS:,}")
    if not 1 <= args.eval_episodes <= 100_000:
        raise ConfigError("--eval-episodes", args.eval_episodes, "must be in 1..100,000")


def _cmd_run(args: argparse.Namespace) -> int:
    from ctxtree.interrupts import Interrupted, catching
    from ctxtree.job import load_job
    from ctxtree.lease import holding
    from ctxtree.storage_errors import StorageFull, StorageUnavailable, storage_fault

    job = load_job(args.job, overrides=args.set)
    run_dir = args.run_dir or f"runs/{job.name}"
    try:
        with catching(), holding(run_dir, command="ctxtree run", take_over=args.take_over):
            return _run_job(job, run_dir, args.address)
    except (StorageFull, StorageUnavailable, OSError) as err:
        fault = err if isinstance(err, StorageFull | StorageUnavailable) else storage_fault(err)
        if fault is None:
            raise
        full = isinstance(fault, StorageFull)
        print(
            f"ctxtree: storage {'full' if full else 'unavailable'} ({fault}); what was stored "
            f"is intact: {'free space' if full else 'once it is back'}, resume with: "
            f"ctxtree run {args.job} --run-dir {run_dir}",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT if full else EXIT_UNAVAILABLE
    except Interrupted as stop:
        from ctxtree.run_status import trained_nodes

        print(
            f"ctxtree: interrupted ({stop}) after {trained_nodes(run_dir)} nodes; resume with: "
            f"ctxtree run {args.job} --run-dir {run_dir}",
            file=sys.stderr,
        )
        return stop.exit_code


def _run_job(job: JobConfig, run_dir: str, address: str | None) -> int:
    if job.experiment is not None:
        from ctxtree.experiments.report import headline
        from ctxtree.experiments.runner import run_experiment

        outcome = run_experiment(job, run_dir, address=address)
        print(headline(run_dir))
        return EXIT_OK if outcome.ok else EXIT_FAILED
    from ctxtree.tree.driver import run_job
    from ctxtree.tree.view import render_tree

    tree = run_job(job, run_dir, address=address)
    print(render_tree(run_dir))
    return EXIT_OK if tree.ok else EXIT_FAILED


def _check_run_dir(run_dir: str, *, tree: bool = False) -> None:
    """A run directory a reading command can work on (stored files that turn out unreadable
    are named by :class:`ctxtree.run_dir.RunDir` as they are read).

    Args:
        tree: the command needs a tree (``nodes.parquet``), not an experiment.
    """
    from ctxtree.run_dir import open_run

    run = open_run(run_dir)
    if not run.exists("nodes.parquet"):
        if run.read_job().experiment is None:
            raise ConfigError("run_dir", run_dir, "holds a tree run but no nodes.parquet")
        if tree:
            raise ConfigError(
                "run_dir", run_dir, "is an experiment; its trees are cells/<cell>/algo1"
            )


def _cmd_report(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ctxtree.experiments.report import write_report

    if args.out is not None and Path(args.out).exists() and not Path(args.out).is_dir():
        raise ConfigError("--out", args.out, "exists and is not a directory")
    from ctxtree.lease import holding

    _check_run_dir(args.run_dir)
    # a report written into the run directory is a writer there; elsewhere it only reads
    lease = holding(args.run_dir, command="ctxtree report") if args.out is None else None
    try:
        with lease or contextlib.nullcontext():
            index = write_report(args.run_dir, out=args.out)
    except ConfigError:
        raise
    except (FileNotFoundError, ValueError) as err:
        raise ConfigError("run_dir", args.run_dir, str(err)) from None
    print(f"wrote {index}")
    return EXIT_OK


def _cmd_tree(args: argparse.Namespace) -> int:
    from ctxtree.tree.view import render_tree

    _check_run_dir(args.run_dir, tree=True)
    print(render_tree(args.run_dir))
    return EXIT_OK


def _cmd_status(args: argparse.Namespace) -> int:
    from ctxtree.run_status import render_status, watch_status

    if args.watch is not None and not (0.1 <= args.watch <= 3600):
        raise ConfigError("--watch", args.watch, "must be between 0.1 and 3600 seconds")
    if args.watch is not None and args.json:
        raise ConfigError("--json", True, "cannot be combined with --watch")
    _check_run_dir(args.run_dir)
    if args.watch is None:
        print(render_status(args.run_dir, as_json=args.json))
        return EXIT_OK
    with contextlib.suppress(KeyboardInterrupt):  # Ctrl-C stops the watching, not the run
        watch_status(
            args.run_dir, interval=args.watch, stream=sys.stdout, redraw=sys.stdout.isatty()
        )
    return EXIT_OK


def _cmd_serve(args: argparse.Namespace) -> int:
    from ctxtree.serving.app import (
        ServeOptions,
        check_port_free,
        choose_ingress,
        joins_cluster,
        serve_forever,
    )
    from ctxtree.tree.composite import CompositePolicy

    _check_run_dir(args.run_dir, tree=True)  # refuse an unfinished tree before Ray starts
    try:
        CompositePolicy.load(args.run_dir)
    except ConfigError:
        raise
    except ValueError as err:
        raise ConfigError("run_dir", args.run_dir, str(err)) from None
    for flag, value in (
        ("--max-body-mb", args.max_body_mb),
        ("--request-timeout", args.request_timeout),
        ("--replicas", args.replicas),
    ):
        if value <= 0:
            raise ConfigError(flag, value, "must be above 0")
    joined = joins_cluster(args.address)
    ingress = choose_ingress(args.ingress, joined=joined, replicas=args.replicas)
    if not joined:
        check_port_free(args.host, args.port)
    options = ServeOptions(
        host=args.host,
        port=args.port,
        address=args.address,
        max_batch=args.max_batch,
        max_body_bytes=int(args.max_body_mb * 1024 * 1024),
        request_timeout_s=args.request_timeout,
        replicas=args.replicas,
        ingress=ingress,
    )
    serve_forever(args.run_dir, options)
    return EXIT_OK


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ctxtree", description="Contextual RL with value-embedding clustering on Ray."
    )
    noise = parser.add_mutually_exclusive_group()
    noise.add_argument("-q", "--quiet", action="store_true", help="warnings and errors only")
    noise.add_argument("-v", "--verbose", action="store_true", help="also debug lines")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("validate", help="check a job file; print a one-screen summary")
    p.add_argument("job", help="job YAML file")
    _add_set(p)
    p.set_defaults(func=_cmd_validate)
    p = sub.add_parser("contexts", help="sample a job's context set and write it as Parquet")
    p.add_argument("job", help="job YAML file")
    p.add_argument("--out", required=True, help="output Parquet file")
    p.set_defaults(func=_cmd_contexts)
    _add_train(sub)
    _add_run(sub)
    p = sub.add_parser("report", help="write a run's report (tables, plots, index.html)")
    p.add_argument("run_dir", help="run directory (an experiment or a single tree)")
    p.add_argument("--out", help="report directory (default: RUN_DIR/report)")
    p.set_defaults(func=_cmd_report)
    p = sub.add_parser("tree", help="print a run's cluster tree")
    p.add_argument("run_dir", help="run directory or URI")
    p.set_defaults(func=_cmd_tree)
    _add_status(sub)
    _add_serve(sub)
    return parser


def _add_train(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """``ctxtree train``: one policy on all of a job's contexts."""
    p = sub.add_parser("train", help="train one contextual policy on all of a job's contexts")
    p.add_argument("job", help="job YAML file")
    p.add_argument("--out", required=True, help="output directory (checkpoint, history, ...)")
    p.add_argument("--algorithm", choices=["ppo", "a2c", "appo"], help="override the job's")
    p.add_argument("--architecture", choices=["f0", "f1"], help="critic; default: the job's")
    p.add_argument("--env-steps", type=int, help="budget; default: training.env_steps")
    p.add_argument("--eval-episodes", type=int, default=50, help="greedy episodes at the end")
    p.add_argument("--address", help="Ray cluster to join (default: RAY_ADDRESS or local)")
    p.set_defaults(func=_cmd_train)


def _add_run(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """``ctxtree run``: Algorithm 1 or the comparison, resumable."""
    p = sub.add_parser(
        "run", help="run Algorithm 1 (or, with an experiment section, the comparison); resumable"
    )
    p.add_argument("job", help="job YAML file")
    _add_set(p)
    p.add_argument("--run-dir", help="run directory or URI (default: runs/<job name>)")
    p.add_argument("--address", help="Ray cluster to join (default: RAY_ADDRESS or local)")
    p.add_argument(
        "--take-over",
        action="store_true",
        help="take the run directory's lease from a writer that still holds it",
    )
    p.set_defaults(func=_cmd_run)


def _add_status(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """``ctxtree status``: the nodes' states, once or watched."""
    p = sub.add_parser("status", help="which nodes are done, running, pending or failed")
    p.add_argument("run_dir", help="run directory or URI")
    p.add_argument("--json", action="store_true", help="one JSON object per node")
    p.add_argument(
        "--watch",
        type=float,
        nargs="?",
        const=2.0,
        default=None,
        metavar="SECONDS",
        help="refresh every SECONDS (default 2) until the run has finished; Ctrl-C stops",
    )
    p.set_defaults(func=_cmd_status)


def _add_serve(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """``ctxtree serve``: the composite policy over HTTP."""
    p = sub.add_parser("serve", help="serve a run's composite policy over HTTP (Ray Serve)")
    p.add_argument("run_dir", help="run directory or URI of a finished run")
    p.add_argument("--host", default="127.0.0.1", help="bind address (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8000)
    p.add_argument("--max-batch", type=int, default=4096, help="largest batch per request")
    p.add_argument(
        "--max-body-mb", type=float, default=16.0, help="largest request body (413 above it)"
    )
    p.add_argument(
        "--request-timeout", type=float, default=30.0, help="seconds per request (Ray Serve)"
    )
    p.add_argument("--replicas", type=int, default=1, help="server processes (Ray Serve)")
    p.add_argument("--address", help="Ray cluster to join (default: RAY_ADDRESS or local)")
    p.add_argument(
        "--ingress",
        choices=["auto", "direct", "proxy"],
        default="auto",
        help="direct: the replica answers HTTP itself (no proxy hop); proxy: Ray Serve's "
        "proxy in front; auto (default): direct on a local Ray with one replica",
    )
    p.set_defaults(func=_cmd_serve)


def _add_set(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a job field, VALUE as YAML (e.g. --set experiment.seeds=[0,1,2])",
    )


def _quiet_libraries() -> None:
    """Keep library notices out of the CLI's output; ctxtree prints its own progress.

    RLlib's per-build notices ("running on the new API stack") and deprecation warnings of
    its own internals, Ray's start-up lines, and Tune's "Configuration for experiment" box
    per level (its new console output ignores ``verbose=0``; the classic one, chosen by
    Ray's ``RAY_AIR_NEW_OUTPUT=0``, honours it). Errors still show.
    """
    for name in ("ray.rllib", "ray.tune", "ray._private.worker", "ray._common.deprecation"):
        logging.getLogger(name).setLevel(logging.ERROR)
    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code."""
    args = _parser().parse_args(argv)
    configure(logging.WARNING if args.quiet else logging.DEBUG if args.verbose else logging.INFO)
    _quiet_libraries()
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except ConfigError as err:
        print(f"ctxtree: bad input: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
