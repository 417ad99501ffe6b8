"""Fan-out: 2 and 4 sibling nodes under one Tuner vs the same trials one after another.

Each trial is ctxtree's node trainable (PPO, F1 critic) on the Figure 2 toy job with the same
budget; one untimed warm-up Tuner first (the first trials of a Ray session pay worker start-up
and imports). Parallel efficiency = sequential / (parallel x min(CPUs, trials)); target on 2 CPUs:
>= 0.85 for the median over repeats. Both sides include Tune's start-up per Tuner, as a driver
level does. Repeats are interleaved (each takes both sibling counts, parallel then sequential),
so a second of fixed cost that one repeat pays does not decide the figure.

    python bench/fanout.py [--env-steps 12000] [--repeats 3] [--smoke]
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import ray
import yaml
from ray import tune

from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import parse_job
from ctxtree.ray_session import LOCAL_CPUS, start_ray
from ctxtree.tree.trial import FixedPlans, plan_trial, trial_trainable

os.environ.setdefault("OMP_NUM_THREADS", "1")

from common import bench_parser, write_result

JOB = Path(__file__).resolve().parents[1] / "jobs" / "demo-toy.yaml"
TARGET = 0.85


def fit(job, contexts, node_ids: list[str], storage: str, name: str) -> float:
    """Wall time of one Tuner training ``node_ids`` (each on all contexts)."""
    members = contexts.ids.tolist()
    plans = FixedPlans({nid: plan_trial(job, node_id=nid, members=members) for nid in node_ids})
    trainable = trial_trainable(job=job, contexts=contexts, plans=plans)
    tuner = tune.Tuner(
        trainable,
        param_space={"node_id": tune.grid_search(node_ids)},
        run_config=tune.RunConfig(name=name, storage_path=storage, verbose=0),
    )
    start = time.perf_counter()
    results = tuner.fit()
    elapsed = time.perf_counter() - start
    assert not results.errors, results.errors
    in_trial = [r.metrics["now"] - r.metrics["trial_start"] for r in results]
    print(f"  {name}: {elapsed:.1f}s wall, in-trial {', '.join(f'{t:.1f}s' for t in in_trial)}")
    return elapsed


def efficiency(job, contexts, n: int, cpus: int, storage: str, tag: str) -> dict[str, float]:
    """One measurement of ``n`` siblings: one Tuner for all of them, then one each."""
    ids = [f"0.{j}" for j in range(n)]
    parallel = fit(job, contexts, ids, storage, f"par{n}-{tag}")
    sequential = sum(fit(job, contexts, [i], storage, f"seq{n}-{i}-{tag}") for i in ids)
    eff = sequential / (parallel * min(cpus, n))
    print(f"{n} siblings: parallel {parallel:.1f}s, sequential {sequential:.1f}s, eff {eff:.3f}")
    return {"parallel_s": parallel, "sequential_s": sequential, "efficiency": eff}


def summarise(samples: list[dict[str, float]]) -> dict[str, Any]:
    """The repeats of one sibling count: each repeat's figures, and the efficiency's min/median."""
    effs = [s["efficiency"] for s in samples]
    return {
        "efficiency_median": round(statistics.median(effs), 3),
        "efficiency_min": round(min(effs), 3),
        "repeats": [{k: round(v, 3) for k, v in s.items()} for s in samples],
    }


def main() -> None:
    parser = bench_parser(__doc__)
    parser.add_argument("--env-steps", type=int, default=12000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    counts = (2, 4)
    if args.smoke:
        args.env_steps, args.repeats, counts = 1000, 1, (2,)
    data = yaml.safe_load(JOB.read_text())
    data["training"]["env_steps"] = args.env_steps
    job = parse_job(data)
    contexts = sample_contexts(job.contexts)
    start_ray()
    cpus = int(ray.cluster_resources().get("CPU", LOCAL_CPUS))
    samples: dict[int, list[dict[str, float]]] = {n: [] for n in counts}
    with tempfile.TemporaryDirectory() as storage:
        fit(job, contexts, ["warm-up"], storage, "warm-up")  # Ray worker start-up, imports
        for rep in range(args.repeats):
            for n in counts:
                samples[n].append(efficiency(job, contexts, n, cpus, storage, f"r{rep}"))
    details = {str(n): summarise(s) for n, s in samples.items()}
    worst = min(d["efficiency_median"] for d in details.values())
    path = write_result(
        name="fanout",
        metric="parallel efficiency of sibling nodes under one Tuner, median over repeats "
        "(worst of 2 and 4 siblings)",
        value=worst,
        unit="ratio",
        target=f">= {TARGET} on {cpus} CPUs",
        passed=worst >= TARGET,
        details={
            "cpus": cpus,
            "env_steps_per_node": args.env_steps,
            "repeats": args.repeats,
            "by_siblings": details,
        },
        smoke=args.smoke,
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
