"""Training throughput (sampling + learning env steps/s): PPO with F1 vs F0 vs RLlib's default.

RLlib's default PPO module refuses Dict observations, so it runs on a flat-Box copy of the
same env (state and context concatenated by gymnasium's FlattenObservation), with the same
hyperparameters and hidden sizes. RLlib's default shares one encoder between actor and critic
(``vf_share_layers=True``: half the network of F0/F1); ``ppo-separate`` is the same default
module with ``vf_share_layers=False``, the architecture-matched comparison. A2C and APPO (F1)
are recorded too. Repeats are interleaved (each variant once per round) in one Ray session;
min/median reported. Torch: one intra-op thread per process (OMP_NUM_THREADS=1,
torch.set_num_threads(1)).

    python bench/train_throughput.py [--iterations 4] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym
import ray
import torch
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.tune.registry import register_env

from ctxtree.envs import make_env
from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import load_job
from ctxtree.ray_session import start_ray
from ctxtree.training.algorithm import build_algorithm_config, env_steps_of

from common import write_result

torch.set_num_threads(1)
JOB = Path(__file__).resolve().parents[1] / "jobs" / "dummy-cartpole.yaml"
FLAT_ENV = "ctxtree-flat"
TARGET = 0.9


def _flat_env(config: dict) -> gym.Env:
    return gym.wrappers.FlattenObservation(make_env(config))


def build(variant: str, job, contexts):
    """An Algorithm for one variant: ppo-f1, ppo-f0, ppo-default, ppo-separate, a2c-f1, ..."""
    algorithm, arch = variant.split("-")
    cfg = build_algorithm_config(
        job=job,
        contexts=contexts,
        algorithm=algorithm,
        architecture=arch if arch in ("f0", "f1") else "f1",
    )
    if arch in ("default", "separate"):
        register_env(FLAT_ENV, _flat_env)
        cfg.environment(FLAT_ENV).rl_module(
            rl_module_spec=RLModuleSpec(),
            model_config=DefaultModelConfig(
                fcnet_hiddens=list(job.training.model.hidden),
                fcnet_activation=job.training.model.activation,
                vf_share_layers=arch == "default",
            ),
        )
    return cfg.build_algo()


def measure(variant: str, job, contexts, iterations: int) -> float:
    """Env steps/s over ``iterations`` train() calls after one warm-up iteration."""
    algo = build(variant, job, contexts)
    try:
        before = env_steps_of(algo.train())
        start = time.perf_counter()
        for _ in range(iterations):
            after = env_steps_of(algo.train())
        return (after - before) / (time.perf_counter() - start)
    finally:
        algo.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    job = load_job(JOB)
    contexts = sample_contexts(job.contexts)
    start_ray()
    variants = ["ppo-f1", "ppo-f0", "ppo-default", "ppo-separate", "a2c-f1", "appo-f1"]
    samples: dict[str, list[float]] = {v: [] for v in variants}
    for _ in range(args.repeats):
        for v in variants:
            samples[v].append(measure(v, job, contexts, args.iterations))
            print(f"{v:<12} {samples[v][-1]:8.0f} env steps/s", flush=True)
    table = {
        v: {
            "min": round(min(s), 1),
            "median": round(statistics.median(s), 1),
            "all": [round(x, 1) for x in s],
        }
        for v, s in samples.items()
    }
    ratio = table["ppo-f1"]["median"] / table["ppo-default"]["median"]
    ratio_f0 = table["ppo-f0"]["median"] / table["ppo-default"]["median"]
    ratio_sep = table["ppo-f1"]["median"] / table["ppo-separate"]["median"]
    print(
        f"F1 / default = {ratio:.3f}, F0 / default = {ratio_f0:.3f}, "
        f"F1 / default-separate = {ratio_sep:.3f}"
    )
    path = write_result(
        name="train_throughput",
        metric="PPO env steps/s (sampling + learning), F1 module / RLlib default module",
        value=round(ratio, 3),
        unit="ratio",
        target=f">= {TARGET}",
        passed=ratio >= TARGET,
        details={
            "job": "dummy-cartpole",
            "iterations_per_repeat": args.iterations,
            "repeats": args.repeats,
            "torch_threads": torch.get_num_threads(),
            "env_steps_per_s": table,
            "f0_over_default": round(ratio_f0, 3),
            "f1_over_default_separate": round(ratio_sep, 3),
            "ray": ray.__version__,
        },
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
