"""Training throughput (sampling + learning env steps/s): PPO with F1 vs F0 vs RLlib's default.

Every variant trains on the numpy vector env that training uses, with ctxtree's
hyperparameters. RLlib's default PPO module refuses Dict observations, so it runs on a
flat-Box view of the same vector env (state and context concatenated by gymnasium's vector
FlattenObservation) with the same hidden sizes, and on RLlib's own ``SingleAgentEnvRunner``
(ctxtree's ``BulkEnvRunner`` takes Dict observations): the module comparison (the headline,
F1 / default) is made on that runner for both (``*-std``); ``ppo-f1`` and ``ppo-f0`` are the
configs ctxtree trains (bulk runner), so ``ppo-f1 / ppo-f1-std`` is what the bulk runner
buys. RLlib's default shares one encoder between actor and critic (``vf_share_layers=True``:
half the network of F0/F1); ``ppo-separate-std`` is the same default
module with ``vf_share_layers=False``, the architecture-matched comparison. A2C and APPO (F1)
are recorded too. Repeats are interleaved (each variant once per round) in one Ray session;
min/median reported. Torch: one intra-op thread per process (OMP_NUM_THREADS=1,
torch.set_num_threads(1)).

    python bench/train_throughput.py [--iterations 4] [--repeats 3] [--smoke]
"""

from __future__ import annotations

import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym
import ray
import torch
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner
from ray.tune.registry import register_env

from ctxtree.envs.contexts import sample_contexts
from ctxtree.envs.registry import make_vector_env
from ctxtree.job import load_job
from ctxtree.ray_session import start_ray
from ctxtree.training.algorithm import build_algorithm_config, env_steps_of

from common import bench_parser, min_median, write_result

torch.set_num_threads(1)
JOB = Path(__file__).resolve().parents[1] / "jobs" / "dummy-cartpole.yaml"
FLAT_ENV = "ctxtree-flat"
TARGET = 0.9


VARIANTS = [
    "ppo-f1",
    "ppo-f0",
    "ppo-f1-std",
    "ppo-default-std",
    "ppo-separate-std",
    "a2c-f1",
    "appo-f1",
]


def _flat_vector_env(config: dict) -> gym.vector.VectorEnv:
    return gym.wrappers.vector.FlattenObservation(make_vector_env(config))


def build(variant: str, job, contexts):
    """An Algorithm for one variant: ALGO-ARCH[-std] (std: RLlib's own env runner)."""
    algorithm, arch, *runner = variant.split("-")
    cfg = build_algorithm_config(
        job=job,
        contexts=contexts,
        algorithm=algorithm,
        architecture=arch if arch in ("f0", "f1") else "f1",
    )
    if runner:
        cfg.env_runners(env_runner_cls=SingleAgentEnvRunner)
    if arch in ("default", "separate"):
        register_env(FLAT_ENV, _flat_vector_env)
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
    parser = bench_parser(__doc__)
    parser.add_argument("--iterations", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    if args.smoke:
        args.iterations, args.repeats = 1, 1
    job = load_job(JOB)
    contexts = sample_contexts(job.contexts)
    start_ray()
    samples: dict[str, list[float]] = {v: [] for v in VARIANTS}
    for _ in range(args.repeats):
        for v in VARIANTS:
            samples[v].append(measure(v, job, contexts, args.iterations))
            print(f"{v:<12} {samples[v][-1]:8.0f} env steps/s", flush=True)
    table = {v: min_median(s) | {"all": [round(x, 1) for x in s]} for v, s in samples.items()}
    ratio = table["ppo-f1-std"]["median"] / table["ppo-default-std"]["median"]
    ratio_sep = table["ppo-f1-std"]["median"] / table["ppo-separate-std"]["median"]
    bulk = table["ppo-f1"]["median"] / table["ppo-f1-std"]["median"]
    print(
        f"F1 / default = {ratio:.3f}, F1 / default-separate = {ratio_sep:.3f} "
        f"(RLlib's runner); bulk runner / RLlib's runner (F1) = {bulk:.2f}"
    )
    path = write_result(
        name="train_throughput",
        metric="PPO env steps/s (sampling + learning), F1 module / RLlib default module, "
        "both on RLlib's env runner",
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
            "f1_over_default_separate": round(ratio_sep, 3),
            "bulk_runner_over_rllib_runner_f1": round(bulk, 3),
            "ray": ray.__version__,
        },
        smoke=args.smoke,
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
