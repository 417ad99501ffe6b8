"""One policy: the RLlib AlgorithmConfig a job asks for, and the training loop with its budget.

``build_algorithm_config`` turns the job's ``training`` section (plus the env family's
defaults) into a PPO, APPO or A2C config with the F0 or F1 module; ``train_policy`` runs it
until the env-step budget is spent, reporting progress, and fails loudly when an iteration
samples nothing (e.g. APPO asking for more CPUs than exist).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol, cast

import numpy as np
from ray.rllib.algorithms.algorithm import Algorithm
from ray.rllib.algorithms.algorithm_config import AlgorithmConfig
from ray.rllib.algorithms.appo import APPOConfig
from ray.rllib.core import DEFAULT_MODULE_ID
from ray.rllib.core.learner.learner_group import LearnerGroup
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.rllib.utils.metrics import (
    ALL_MODULES,
    ENV_RUNNER_RESULTS,
    EPISODE_RETURN_MEAN,
    LEARNER_RESULTS,
    NUM_ENV_STEPS_SAMPLED_LIFETIME,
    NUM_MODULE_STEPS_TRAINED_LIFETIME,
)

from ctxtree.config import ConfigError, JobConfig
from ctxtree.config.defaults import ResolvedHyperparameters, resolve_hyperparameters
from ctxtree.config.training import Algorithm as AlgorithmName
from ctxtree.config.training import Architecture, TrainingConfig
from ctxtree.envs import env_config, register_envs
from ctxtree.envs.contexts import ContextSet
from ctxtree.families import family_spec
from ctxtree.models.a2c import A2CConfig
from ctxtree.models.eager_torch import keep_compiler_unloaded
from ctxtree.models.f0 import F0Module
from ctxtree.models.f1 import F1Module
from ctxtree.models.learners import PPOLearner
from ctxtree.models.ppo import PPOConfig
from ctxtree.training.env_runner import BulkEnvRunner

ALGORITHM_CONFIGS: dict[str, type[AlgorithmConfig]] = {
    "ppo": PPOConfig,
    "a2c": A2CConfig,
    "appo": APPOConfig,
}
MODULES = {"f0": F0Module, "f1": F1Module}
# RLlib's notice on every config ("You are running PPO on the new API stack!") is noise:
# ctxtree only runs the new API stack. RLlib sets its logger's level when it is imported,
# so this comes after the import.
logging.getLogger("ray.rllib").setLevel(logging.ERROR)
EVALUATE_ONLY_ON_REQUEST = 10**9
MIN_STEPS_PER_ITERATION = 1000


class NoSamplesError(RuntimeError):
    """Iterations sample or train nothing (RLlib would otherwise go on returning empty results)."""


def module_spec(
    *, architecture: str, contexts: ContextSet, training: TrainingConfig, family: str
) -> RLModuleSpec:
    """The F0/F1 RLModuleSpec, with the node's context statistics in its model config."""
    observed = contexts.observed.astype(np.float64)
    return RLModuleSpec(
        module_class=MODULES[architecture],
        model_config={
            "hidden": list(training.model.hidden),
            "activation": training.model.activation,
            "embedding_dim": training.model.embedding_dim,
            "action_std": training.model.action_std,
            "context_mean": observed.mean(axis=0).tolist(),
            "context_std": observed.std(axis=0).tolist(),
            "obs_scale": family_spec(family).obs_scale_list(),
        },
    )


def build_algorithm_config(
    *,
    job: JobConfig,
    contexts: ContextSet,
    architecture: Architecture | None = None,
    algorithm: AlgorithmName | None = None,
    seed: int | None = None,
) -> AlgorithmConfig:
    """RLlib config training one policy of ``job`` on ``contexts``.

    Args:
        architecture: "f0" or "f1"; default: the job's ``training.architecture``.
        algorithm: overrides ``training.algorithm`` (to compare algorithms from one job).
        seed: overrides ``training.seed``.
    """
    keep_compiler_unloaded()  # ~1.2 s less per fresh trial process (models/eager_torch.py)
    training = job.training
    if algorithm is not None:
        training = training.model_copy(update={"algorithm": algorithm})
    hyper = resolve_hyperparameters(training, job.env.family)
    cfg = (
        _sampling(ALGORITHM_CONFIGS[training.algorithm](), job=job, contexts=contexts, hyper=hyper)
        .learners(
            num_learners=training.resources.num_learners,
            num_gpus_per_learner=training.resources.gpus_per_learner,
        )
        .resources(num_cpus_for_main_process=training.resources.cpus_per_trial)
        .rl_module(
            rl_module_spec=module_spec(
                architecture=architecture or training.architecture,
                contexts=contexts,
                training=training,
                family=job.env.family,
            )
        )
        .debugging(seed=training.seed if seed is None else seed, log_level="ERROR")
        # An iteration (one progress row, one metrics reduction) spans at least this many
        # env steps; A2C's 128-step updates then share one reduction instead of paying it
        # each (the update rule is unchanged).
        .reporting(
            metrics_num_episodes_for_smoothing=20,
            min_sample_timesteps_per_iteration=MIN_STEPS_PER_ITERATION,
        )
    )
    _greedy_evaluation(cfg)
    _hyperparameters(cfg, hyper, training.algorithm)
    return cfg


def _sampling(
    cfg: AlgorithmConfig, *, job: JobConfig, contexts: ContextSet, hyper: ResolvedHyperparameters
) -> AlgorithmConfig:
    """The env and its runners: the job's vector env over ``contexts``, sampled in bulk."""
    return cfg.environment(
        register_envs(),
        env_config=env_config(
            family=job.env.family, contexts=contexts, max_episode_steps=job.env.max_episode_steps
        ),
    ).env_runners(
        num_env_runners=job.training.num_env_runners,
        num_cpus_per_env_runner=job.training.resources.cpus_per_env_runner,
        num_envs_per_env_runner=hyper.num_envs_per_env_runner,
        rollout_fragment_length="auto",
        # the env creator builds the vector env itself (numpy for the classic families)
        gym_env_vectorize_mode="vector_entry_point",
        env_runner_cls=BulkEnvRunner,
    )


def _greedy_evaluation(cfg: AlgorithmConfig) -> None:
    """``algo.evaluate()``: greedy episodes in the driver's process, one env at a time.

    With several vectorised copies, "the first N finished episodes" over-represents short
    episodes (measured: 152 vs 190 on dummy-cartpole). RLlib only builds a separate (greedy)
    eval runner when an interval is set; without one, evaluate() silently samples the
    *training* runner, exploring. An interval that is never reached builds it without
    evaluating during train().
    """
    cfg.evaluation(
        evaluation_num_env_runners=0,
        evaluation_interval=EVALUATE_ONLY_ON_REQUEST,
        evaluation_duration=20,
        evaluation_duration_unit="episodes",
        evaluation_config=AlgorithmConfig.overrides(explore=False, num_envs_per_env_runner=1),
    )


def _hyperparameters(cfg: AlgorithmConfig, hyper: ResolvedHyperparameters, algo: str) -> None:
    """Set the resolved hyperparameters on a PPO, A2C or APPO config."""
    cfg.training(
        grad_clip_by="norm",
        lr=hyper.lr,
        gamma=hyper.gamma,
        train_batch_size=hyper.train_batch_size,
        grad_clip=hyper.grad_clip,
    )
    if algo in ("ppo", "a2c"):
        if algo == "ppo":
            cfg.learners(learner_class=PPOLearner)
        else:
            cast(A2CConfig, cfg).standardize_advantages = hyper.standardize_advantages
        # ctxtree's PPO and A2C learners check all gradients for nan/inf in one call
        cfg.framework(torch_skip_nan_gradients=True)
        cast(PPOConfig, cfg).training(
            lambda_=hyper.lambda_,
            entropy_coeff=hyper.entropy_coeff,
            vf_loss_coeff=hyper.vf_loss_coeff,
            num_epochs=hyper.num_epochs,
            minibatch_size=hyper.minibatch_size,
            clip_param=hyper.clip_param,
            vf_clip_param=hyper.vf_clip_param,
            use_kl_loss=False,
        )
        return
    appo = cast(APPOConfig, cfg)  # on a small machine: local learner, no aggregator actors
    appo.learners(num_aggregator_actors_per_learner=0)
    appo.reporting(min_time_s_per_iteration=1)  # IMPALA's default of 10 s hides progress
    fragment, minibatch = appo_minibatches(hyper, num_env_runners=cfg.num_env_runners)
    appo.env_runners(rollout_fragment_length=fragment)
    appo.training(
        lambda_=hyper.lambda_,
        entropy_coeff=hyper.entropy_coeff,
        vf_loss_coeff=hyper.vf_loss_coeff,
        clip_param=hyper.clip_param,
        num_epochs=hyper.num_epochs,
        minibatch_size=minibatch,
        use_kl_loss=False,
    )


class AppoMinibatches(NamedTuple):
    """How APPO cuts a train batch: rollout fragments, and minibatches of whole fragments."""

    fragment: int
    """Env steps per sub-env per sample (V-trace runs along each fragment)."""
    minibatch: int | None
    """Rows per SGD minibatch, a multiple of ``fragment``; None: the whole batch."""


def appo_minibatches(hyper: ResolvedHyperparameters, *, num_env_runners: int) -> AppoMinibatches:
    """``minibatch_size`` rounded down to whole rollout fragments (at least one, at most all).

    IMPALA's minibatches are made of whole fragments (V-trace needs their time order), so
    RLlib refuses a minibatch size that is not a multiple of the fragment length; the
    fragment is what RLlib's "auto" would choose: the train batch over all env copies.
    """
    copies = hyper.num_envs_per_env_runner * max(1, num_env_runners)
    fragment = max(1, hyper.train_batch_size // copies)
    if hyper.minibatch_size is None:
        return AppoMinibatches(fragment, None)
    whole = max(fragment, hyper.minibatch_size // fragment * fragment)
    return AppoMinibatches(fragment, min(whole, fragment * copies))


def check_algorithm_config(job: JobConfig, contexts: ContextSet) -> None:
    """Let RLlib validate the job's algorithm config before anything starts (no Ray needed).

    Raises:
        ConfigError: naming ``training`` and RLlib's complaint.
    """
    config = build_algorithm_config(job=job, contexts=contexts)
    try:
        config.validate()
    except ValueError as err:
        message = str(err).split("\n")[0]
        raise ConfigError(
            f"training.{job.training.algorithm}",
            job.training.algorithm,
            f"RLlib refuses the resolved config: {message}",
        ) from None


@dataclass
class TrainResult:
    """What a training run spent and reached."""

    env_steps: int
    iterations: int
    wall_s: float
    return_mean: float
    history: list[dict[str, float]] = field(default_factory=list)


class ProgressFn(Protocol):
    """Called after every training iteration; ``final`` marks the last one."""

    def __call__(self, row: dict[str, float], *, final: bool) -> None: ...


def env_steps_of(result: dict[str, Any]) -> int:
    """Lifetime env steps sampled, from an RLlib result dict."""
    return int(result.get(ENV_RUNNER_RESULTS, {}).get(NUM_ENV_STEPS_SAMPLED_LIFETIME, 0) or 0)


def return_of(result: dict[str, Any]) -> float:
    """Smoothed episode return mean (NaN before the first finished episode)."""
    value = result.get(ENV_RUNNER_RESULTS, {}).get(EPISODE_RETURN_MEAN, math.nan)
    return float(value) if value is not None else math.nan


def trained_steps_of(result: dict[str, Any]) -> int:
    """Lifetime module steps the learner trained on, from an RLlib result dict."""
    learners = result.get(LEARNER_RESULTS, {}).get(ALL_MODULES, {})
    return int(learners.get(NUM_MODULE_STEPS_TRAINED_LIFETIME, 0) or 0)


def train_policy(
    algo: Algorithm,
    *,
    env_steps: int,
    progress: ProgressFn | None = None,
    max_idle_iterations: int = 3,
    stop_return: float | None = None,
) -> TrainResult:
    """Call ``algo.train()`` until ``env_steps`` have been sampled (or, when ``stop_return``
    is given, the smoothed return reaches it). Counts continue across a restored checkpoint,
    while iteration numbers restart at 1 (they count this process's iterations).

    Raises:
        NoSamplesError: when ``max_idle_iterations`` iterations in a row sample no env steps,
            or train on none (e.g. a dead APPO learner thread, aggregator actors waiting
            for CPUs that do not exist).
    """
    start = time.perf_counter()
    history: list[dict[str, float]] = []
    steps = trained = idle = 0
    final = False
    while not final:
        result = algo.train()
        new_steps, new_trained = env_steps_of(result), trained_steps_of(result)
        idle = idle + 1 if (new_steps <= steps or new_trained <= trained) else 0
        if idle >= max_idle_iterations:
            raise NoSamplesError(
                f"{idle} training iterations in a row sampled or trained nothing (at {steps} "
                f"env steps sampled, {trained} trained): the env runners or the learner are "
                "not working (too few CPUs for the requested actors?)"
            )
        steps, trained = new_steps, new_trained
        row = {
            "iteration": float(len(history) + 1),
            "env_steps": float(steps),
            "return_mean": return_of(result),
            "wall_s": time.perf_counter() - start,
        }
        history.append(row)
        reached = stop_return is not None and row["return_mean"] >= stop_return
        final = steps >= env_steps or reached
        if progress is not None:
            progress(row, final=final)
    return TrainResult(
        env_steps=steps,
        iterations=len(history),
        wall_s=time.perf_counter() - start,
        return_mean=last_finite_return(history),
        history=history,
    )


def last_finite_return(history: list[dict[str, float]]) -> float:
    """The latest reported return (iterations that finish no episode report NaN)."""
    for row in reversed(history):
        if math.isfinite(row["return_mean"]):
            return row["return_mean"]
    return math.nan


def learner_embeddings(algo: Algorithm, contexts: np.ndarray) -> np.ndarray:
    """phi_c(contexts) from the learner's (full, trained) F1 module of a live Algorithm."""

    def embed(learner: Any) -> np.ndarray:
        return learner.module[DEFAULT_MODULE_ID].unwrapped().context_embeddings(contexts)

    return next(r.get() for r in learner_group_of(algo).foreach_learner(embed))


def learner_group_of(algo: Algorithm) -> LearnerGroup:
    """The learner group of a built Algorithm (new API stack: always there once built)."""
    if algo.learner_group is None:
        raise RuntimeError("the algorithm has no learner group (was it built?)")
    return algo.learner_group
