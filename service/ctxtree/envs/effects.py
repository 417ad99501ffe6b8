"""Does a context feature change the MDP? The effect check of every simulator parameter that
an effective or transformation feature drives.

A feature that sets a parameter the simulator never reads (gymnasium's Acrobot reads
``LINK_LENGTH_2`` only in ``render()``) makes "true groups" that are one MDP, and a benchmark
on them cannot tell methods apart. For each driven parameter, two copies of the job's env are
built that differ only in that parameter, set to the lowest and the highest value it takes
over the job's contexts (every other parameter as in the context where it is lowest); both
are reset with the same seeds and stepped with the same actions, and the largest difference
in state and in reward is reported. ``ctxtree validate`` and every run refuse a parameter
whose difference is 0 unless the job lists it in ``contexts.accept_no_effect``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace

import numpy as np

from ctxtree.config import JobConfig
from ctxtree.config.base import ConfigError
from ctxtree.envs.base import OBS
from ctxtree.envs.contexts import ContextSet

TOLERANCE = 1e-9
"""Differences at or below this are no effect (float noise of identical computations)."""


@dataclass(frozen=True)
class ParamEffect:
    """What changing one driven parameter across its range does to transitions and rewards."""

    param: str
    features: tuple[str, ...]
    """The job's features that drive it."""
    low: float
    high: float
    state_difference: float
    """Largest absolute difference of any state coordinate, same seeds and actions."""
    reward_difference: float
    """Largest absolute difference of any step's reward."""

    @property
    def varies(self) -> bool:
        """The contexts give the parameter more than one value (else nothing to measure)."""
        return self.high > self.low

    @property
    def has_effect(self) -> bool:
        return max(self.state_difference, self.reward_difference) > TOLERANCE

    def line(self) -> str:
        """One line for ``validate``."""
        verdict = "changes the MDP" if self.has_effect else "NO EFFECT"
        if not self.varies:
            verdict = "one value over the contexts (not measured)"
        return (
            f"{self.param} ({', '.join(self.features)}) over [{self.low:.4g}, {self.high:.4g}]: "
            f"max state difference {self.state_difference:.3g}, max reward difference "
            f"{self.reward_difference:.3g} - {verdict}"
        )


def driven_parameters(job: JobConfig) -> dict[str, tuple[str, ...]]:
    """Each simulator parameter set by an effective feature or a transformation, with the
    features that drive it."""
    out: dict[str, tuple[str, ...]] = {}
    for feature in job.contexts.features:
        if feature.target is not None:
            out[feature.target] = (feature.name,)
    for transform in job.contexts.transformations:
        out[transform.param] = tuple(transform.terms)
    return out


def measure_effects(
    job: JobConfig, contexts: ContextSet, *, episodes: int = 4, steps: int = 100, seed: int = 0
) -> list[ParamEffect]:
    """The effect of every driven parameter of ``job`` over ``contexts`` (see module doc)."""
    with warnings.catch_warnings():  # CARL's float64 bounds and ConfigSpace's: not the user's
        warnings.simplefilter("ignore")
        return [
            _measure(job, contexts, param, features, episodes=episodes, steps=steps, seed=seed)
            for param, features in driven_parameters(job).items()
        ]


def check_effects(job: JobConfig, contexts: ContextSet) -> list[ParamEffect]:
    """The effects, refusing a parameter without one that the job does not accept.

    Raises:
        ConfigError: naming the feature, the parameter and the measured differences.
    """
    driven = driven_parameters(job)
    for name in job.contexts.accept_no_effect:
        if name not in driven:
            raise ConfigError(
                "contexts.accept_no_effect", name, "is not a parameter a feature drives"
            )
    effects = measure_effects(job, contexts)
    for effect in effects:
        accepted = effect.param in job.contexts.accept_no_effect
        if effect.varies and not effect.has_effect and not accepted:
            raise ConfigError(
                f"contexts.features.{effect.features[0]}",
                effect.param,
                f"has no effect on {job.env.family}'s transitions or rewards (over "
                f"[{effect.low:.4g}, {effect.high:.4g}]: max state difference "
                f"{effect.state_difference:.3g}, max reward difference "
                f"{effect.reward_difference:.3g}); list it in contexts.accept_no_effect "
                "to run it deliberately",
            )
    return effects


def _measure(
    job: JobConfig,
    contexts: ContextSet,
    param: str,
    features: tuple[str, ...],
    *,
    episodes: int,
    steps: int,
    seed: int,
) -> ParamEffect:
    values = contexts.params[param]
    row = int(np.argmin(values))
    low, high = float(values.min()), float(values.max())
    envs = [_env(job, contexts, row, param, value) for value in (low, high)]
    state_diff = reward_diff = 0.0
    rng = np.random.default_rng(seed)
    for episode in range(episodes):
        obs = [env.reset(seed=seed + episode, options={"context_id": 0})[0] for env in envs]
        state_diff = max(state_diff, _gap(obs[0][OBS], obs[1][OBS]))
        space = envs[0].action_space
        space.seed(int(rng.integers(2**31)))
        for _ in range(steps):
            action = space.sample()
            out = [env.step(action) for env in envs]
            state_diff = max(state_diff, _gap(out[0][0][OBS], out[1][0][OBS]))
            reward_diff = max(reward_diff, abs(float(out[0][1]) - float(out[1][1])))
            if any(o[2] or o[3] for o in out):
                state_diff = max(state_diff, float(out[0][2] != out[1][2]))
                break
    return ParamEffect(param, features, low, high, state_diff, reward_diff)


def _gap(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(np.asarray(a, np.float64) - np.asarray(b, np.float64))))


def _env(job: JobConfig, contexts: ContextSet, row: int, param: str, value: float):
    """The job's env on one context: row ``row`` with ``param`` set to ``value``."""
    from ctxtree.envs.registry import make_env

    one = contexts.subset([int(contexts.ids[row])])
    params = {k: v.copy() for k, v in one.params.items()}
    params[param][:] = value
    single = replace(one, ids=np.array([0]), params=params)
    return make_env({"family": job.env.family, "contexts": single, "max_episode_steps": None})
