"""The ``training`` section: which RLlib algorithm, its budget, shared and per-algorithm settings.

Shared hyperparameters live in ``training.common``; ``training.ppo``, ``training.a2c`` and
``training.appo`` override them for that algorithm only, so one job file compares all three.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, field_validator

from ctxtree.config.base import MAX_WIDTH, Count, Seed, Steps, StrictSection

Width = Annotated[int, Field(ge=1, le=MAX_WIDTH)]

Algorithm = Literal["ppo", "a2c", "appo"]
Architecture = Literal["f0", "f1"]
"""f0: the critic is an MLP on [s, c]; f1: V(s, c) = phi_s(s)^T phi_c(c)."""


class ModelConfig(StrictSection):
    """Network sizes shared by the F0 and F1 modules."""

    hidden: list[Width] = Field(default=[64, 64], min_length=1, max_length=8)
    """Hidden layer widths of the actor, the F0 critic and each F1 tower."""
    embedding_dim: Width = 8
    """q: size of the F1 embeddings phi_s(s) and phi_c(c)."""
    activation: Literal["tanh", "relu"] = "tanh"
    """Hidden activation."""
    action_std: Literal["state", "free"] = "state"
    """Box actions: the Gaussian's log-std an output of the actor ("state") or one learned
    parameter per action dimension ("free", Stable-Baselines3's default)."""


class Hyperparameters(StrictSection):
    """Hyperparameters every algorithm reads; each override section may replace any of them."""

    lr: float | None = Field(default=None, gt=0)
    """Adam learning rate."""
    gamma: float | None = Field(default=None, gt=0, le=1)
    """Discount factor."""
    lambda_: float | None = Field(default=None, ge=0, le=1, alias="lambda")
    """GAE lambda (PPO, A2C) / V-trace lambda (APPO)."""
    train_batch_size: Count | None = None
    """Env steps per training iteration."""
    minibatch_size: Count | None = None
    """SGD minibatch size (PPO, APPO; APPO's is rounded down to whole rollout fragments of
    train_batch_size / env copies, at least one, since V-trace runs along each fragment)."""
    num_epochs: int | None = Field(default=None, ge=1, le=1000)
    """SGD passes over each batch (PPO, APPO; A2C always does one step)."""
    entropy_coeff: float | None = Field(default=None, ge=0)
    """Entropy bonus coefficient."""
    vf_loss_coeff: float | None = Field(default=None, ge=0)
    """Value-loss coefficient."""
    grad_clip: float | None = Field(default=None, gt=0)
    """Per-tensor gradient-norm clip (per tensor, so the critic's large value-loss gradients on
    Pendulum-scale returns cannot shrink the actor's step, as a global-norm clip would)."""
    clip_param: float | None = Field(default=None, gt=0)
    """Policy ratio clip (PPO, APPO)."""
    vf_clip_param: float | None = Field(default=None, gt=0)
    """PPO value clip on the squared error; the default is effectively off (1e6): returns of
    -1000 (Pendulum) would otherwise be clamped to a constant, gradient-free loss."""


class A2CHyperparameters(Hyperparameters):
    """A2C's overrides: no epochs or minibatches (``common.*`` ones apply to PPO/APPO only)."""

    standardize_advantages: bool | None = None
    """Standardise each batch's advantages (what RLlib's GAE does for PPO) or use them as
    computed (Stable-Baselines3's A2C and the original algorithm)."""

    @field_validator("num_epochs", "minibatch_size")
    @classmethod
    def _one_step(cls, value: int | None) -> int | None:
        if value is not None:
            raise ValueError("A2C takes one gradient step per batch (no epochs or minibatches)")
        return value


class Resources(StrictSection):
    """What every trial reserves: its own process, its remote env runners and learners.

    Where a policy trains, not what it learns: these fields are not part of a run's config
    hash, so a run started on a small machine resumes on a bigger one (trials started after
    the change reserve the new amounts). Each trial is one Ray placement group (RLlib's own
    resource request for the config: the trial's bundle, one per remote env runner, one per
    remote learner), so its env runner and learner actors start inside what it reserved.
    """

    cpus_per_trial: int = Field(default=1, ge=1, le=1024)
    """CPUs of the trial's own process: the algorithm, its local env runner (sampling there
    when ``training.num_env_runners`` is 0) and its local learner (``num_learners`` 0)."""
    cpus_per_env_runner: int = Field(default=1, ge=1, le=1024)
    """CPUs of each remote env runner (``training.num_env_runners`` of them)."""
    num_learners: int = Field(default=0, ge=0, le=1024)
    """Remote learner actors per policy (data-parallel); 0 trains in the trial's process."""
    gpus_per_learner: float = Field(default=0, ge=0, le=64)
    """GPUs of each learner (of the trial's own process when ``num_learners`` is 0);
    fractions share one GPU between trials. 0: the learner trains on CPU."""


class TrainingConfig(StrictSection):
    """How every policy of the job is trained."""

    algorithm: Algorithm = "ppo"
    """RLlib algorithm: ppo, a2c (ctxtree's own, on the new API stack) or appo."""
    env_steps: Steps = 20_000
    """Budget per policy in env steps (training stops at the first iteration reaching it)."""
    seed: Seed = 0
    """Training seed (RLlib config.debugging(seed=...)); docs/method.md: what still varies."""
    num_env_runners: int = Field(default=0, ge=0, le=1024)
    """Remote env runners per policy; 0 samples in the learner's process (best on 2 CPUs).
    Their CPUs: ``resources.cpus_per_env_runner``."""
    num_envs_per_env_runner: int | None = Field(default=None, ge=1, le=4096)
    """Vectorised env copies per runner (each seeded differently); default: ctxtree's
    defaults table per family and algorithm (``ctxtree.config.defaults``)."""
    resources: Resources = Resources()
    """CPUs, learners and GPUs every trial reserves (tree nodes, baselines, prune tests)."""
    architecture: Architecture = "f1"
    """Critic architecture: f1 = phi_s(s)^T phi_c(c) (Algorithm 1), f0 = MLP on concat."""
    model: ModelConfig = ModelConfig()
    """Network sizes."""
    common: Hyperparameters = Hyperparameters()
    """Shared hyperparameters (unset fields take the env family's defaults)."""
    ppo: Hyperparameters = Hyperparameters()
    """Overrides for PPO."""
    a2c: A2CHyperparameters = A2CHyperparameters()
    """Overrides for A2C."""
    appo: Hyperparameters = Hyperparameters()
    """Overrides for APPO."""
