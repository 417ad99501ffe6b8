"""The ``ctxtree`` command: validate a job, write its context set, train a policy.

Exit codes: 0 done, 1 the job failed (everything it produced is stored), 2 bad input (nothing
started). Results go to stdout; logs and errors go to stderr.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence

from ctxtree.config import ConfigError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def _cmd_validate(args: argparse.Namespace) -> int:
    from ctxtree.job import load_job
    from ctxtree.summary import job_summary

    job = load_job(args.job)
    print(job_summary(job))
    return EXIT_OK


def _cmd_contexts(args: argparse.Namespace) -> int:
    from ctxtree.contexts import sample_contexts, write_contexts
    from ctxtree.job import load_job

    job = load_job(args.job)
    contexts = sample_contexts(job.contexts)
    write_contexts(contexts, args.out, job_name=job.name)
    print(f"wrote {len(contexts)} contexts of job {job.name} to {args.out}")
    return EXIT_OK


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ctxtree", description="Contextual RL with value-embedding clustering on Ray."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("validate", help="check a job file; print a one-screen summary")
    p.add_argument("job", help="job YAML file")
    p.set_defaults(func=_cmd_validate)
    p = sub.add_parser("contexts", help="sample a job's context set and write it as Parquet")
    p.add_argument("job", help="job YAML file")
    p.add_argument("--out", required=True, help="output Parquet file")
    p.set_defaults(func=_cmd_contexts)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code."""
    args = _parser().parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except ConfigError as err:
        print(f"ctxtree: invalid job: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
