"""Training one contextual policy on a whole context set (``ctxtree train``): pi_base's unit.

Writes, under the output directory: ``checkpoint/`` (RLlib Algorithm checkpoint),
``history.csv`` (per iteration: env steps, smoothed return, wall time), ``embeddings.parquet``
(F1 only: context id and phi_c under the value metric), and ``summary.json``.
"""

from __future__ import annotations

import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pyarrow as pa

from ctxtree.config import ConfigError, JobConfig
from ctxtree.config.training import Algorithm as AlgorithmName
from ctxtree.config.training import Architecture
from ctxtree.console import shown_return
from ctxtree.envs import env_config, make_env
from ctxtree.envs.contexts import ContextSet, sample_contexts
from ctxtree.ray_session import start_ray
from ctxtree.run_dir import write_parquet
from ctxtree.training.policy import GreedyPolicy, greedy_returns

if TYPE_CHECKING:
    from ctxtree.training.algorithm import TrainResult


@dataclass(frozen=True)
class TrainRequest:
    """What ``ctxtree train`` was asked to do."""

    job: JobConfig
    out: str
    algorithm: AlgorithmName | None = None
    architecture: Architecture | None = None
    env_steps: int | None = None
    eval_episodes: int = 50
    address: str | None = None


@dataclass(frozen=True)
class TrainSummary:
    """What a single-policy training produced."""

    job: str
    algorithm: AlgorithmName
    architecture: Architecture
    contexts: int
    env_steps: int
    iterations: int
    wall_s: float
    train_return: float
    eval_return_mean: float
    eval_return_se: float
    eval_episodes: int
    checkpoint: str

    def table(self) -> str:
        """A small two-column table for the terminal."""
        rows = [
            ("job", self.job),
            ("algorithm", f"{self.algorithm} ({self.architecture} critic)"),
            ("contexts", self.contexts),
            ("env steps", self.env_steps),
            ("iterations", self.iterations),
            ("wall time", f"{self.wall_s:.1f} s"),
            ("training return", f"{self.train_return:.2f}"),
            (
                "greedy return",
                f"{self.eval_return_mean:.2f} ± {self.eval_return_se:.2f} "
                f"(SE, {self.eval_episodes} episodes)",
            ),
            ("checkpoint", self.checkpoint),
        ]
        return "\n".join(f"{k:<16} {v}" for k, v in rows)


def _progress(row: dict[str, float], *, final: bool) -> None:
    print(
        f"  iter {int(row['iteration']):4d}  env steps {int(row['env_steps']):8d}  "
        f"return {shown_return(row['return_mean'])}  {row['wall_s']:7.1f} s",
        file=sys.stderr,
        flush=True,
    )


def _check_out(out: Path) -> None:
    """Refuse to overwrite another run's results."""
    if out.exists() and any(out.iterdir()):
        raise ConfigError("--out", str(out), "directory exists and is not empty")


def train_single_policy(request: TrainRequest) -> TrainSummary:
    """Train, checkpoint and greedily evaluate one policy on all of the job's contexts."""
    job, out = request.job, Path(request.out)
    _check_out(out)
    contexts = sample_contexts(job.contexts)
    architecture = request.architecture or job.training.architecture
    algorithm = request.algorithm or job.training.algorithm
    budget = request.env_steps or job.training.env_steps
    result = _train_and_save(
        request, contexts=contexts, algorithm=algorithm, architecture=architecture, budget=budget
    )
    write_parquet(out / "contexts.parquet", contexts.to_arrow(metadata={"ctxtree.job": job.name}))
    _write_history(out / "history.csv", result.history)
    returns = _greedy_eval(
        job, contexts=contexts, ckpt=out / "checkpoint", episodes=request.eval_episodes
    )
    summary = TrainSummary(
        job=job.name,
        algorithm=algorithm,
        architecture=architecture,
        contexts=len(contexts),
        env_steps=result.env_steps,
        iterations=result.iterations,
        wall_s=result.wall_s,
        train_return=result.return_mean,
        eval_return_mean=float(returns.mean()),
        eval_return_se=float(returns.std(ddof=1) / np.sqrt(len(returns))),
        eval_episodes=len(returns),
        checkpoint=str(out / "checkpoint"),
    )
    (out / "summary.json").write_text(json.dumps(asdict(summary), indent=2) + "\n")
    return summary


def _train_and_save(
    request: TrainRequest,
    *,
    contexts: ContextSet,
    algorithm: AlgorithmName,
    architecture: Architecture,
    budget: int,
) -> TrainResult:
    """Check the job fits, train for ``budget`` env steps, save the checkpoint and phi_c."""
    import ray

    from ctxtree.training.algorithm import (
        build_algorithm_config,
        check_algorithm_config,
        learner_embeddings,
        train_policy,
    )
    from ctxtree.training.resources import require_cluster_fits

    job, out = request.job, Path(request.out)
    check_algorithm_config(job, contexts)
    start_ray(request.address)
    require_cluster_fits(job, contexts, ray.cluster_resources())
    config = build_algorithm_config(
        job=job, contexts=contexts, architecture=architecture, algorithm=algorithm
    )
    print(
        f"training {algorithm}/{architecture} on {len(contexts)} contexts of {job.name}, "
        f"{budget} env steps",
        file=sys.stderr,
    )
    algo = config.build_algo()
    try:
        result = train_policy(algo, env_steps=budget, progress=_progress)
        out.mkdir(parents=True, exist_ok=True)
        algo.save_to_path((out / "checkpoint").resolve())
        if architecture == "f1":
            emb = learner_embeddings(algo, contexts.observed)
            table = pa.table(
                {
                    "context_id": pa.array(contexts.ids),
                    "embedding": pa.array(list(emb), pa.list_(pa.float32())),
                }
            )
            write_parquet(out / "embeddings.parquet", table)
    finally:
        algo.stop()
    return result


def _write_history(path: Path, history: list[dict[str, float]]) -> None:
    """Per iteration: env steps, smoothed return and wall time, as CSV."""
    with path.open("w") as fh:
        fh.write("iteration,env_steps,return_mean,wall_s\n")
        for row in history:
            fh.write(
                f"{int(row['iteration'])},{int(row['env_steps'])},"
                f"{row['return_mean']},{row['wall_s']:.3f}\n"
            )


def _greedy_eval(job: JobConfig, *, contexts: ContextSet, ckpt: Path, episodes: int) -> np.ndarray:
    """Greedy returns of the saved policy on the job's contexts, seeded apart from training."""
    env = make_env(
        env_config(
            family=job.env.family, contexts=contexts, max_episode_steps=job.env.max_episode_steps
        )
    )
    return greedy_returns(
        GreedyPolicy.load(ckpt), env, episodes=episodes, seed=job.training.seed + 10_000
    )
