"""The generic adapter from a CARL env to :class:`ContextualEnv` (every CARL family's env).

CARL builds and updates the simulator (``carl.envs``); ctxtree chooses the context itself (a
seeded draw; CARL's default round-robin selector would move vectorised copies in lockstep and
its RandomSelector uses the unseeded global numpy RNG) and pins it in CARL through
``context_id`` with a StaticSelector. Only simulator parameters are handed to CARL: dummy
features never reach it. CARL is imported when the first CARL env is built (about 0.7 s),
not with this module: training's numpy vector envs never need it.
"""

from __future__ import annotations

import functools
import os
import warnings
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from ctxtree.envs.base import OBS, ContextualEnv
from ctxtree.envs.contexts import ContextSet
from ctxtree.families import CarlSource

if TYPE_CHECKING:
    from carl.envs.carl_env import CARLEnv


os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # carl initialises pygame's display at import
# ConfigSpace (under CARL) divides by a zero-width range for unbounded features on every reset.
warnings.filterwarnings("ignore", category=RuntimeWarning, module=r"ConfigSpace\.")


@functools.cache
def _carl_envs() -> Any:
    """``carl.envs``, imported once without the noise its import makes."""
    # carl warns about every optional suite it does not find, with its own "once" filter that
    # overrides the caller's; mute the warning display for the duration of the import only.
    show, warnings.showwarning = warnings.showwarning, lambda *args, **kwargs: None
    try:
        import carl.envs
    finally:
        warnings.showwarning = show
    return carl.envs


def carl_class(name: str) -> type[CARLEnv]:
    """The CARL env class named ``name`` in ``carl.envs`` (``"CARLPendulum"``)."""
    return getattr(_carl_envs(), name)


def carl_contexts(contexts: ContextSet) -> dict[int, dict[str, float]]:
    """The context set as CARL's ``{index: {param: value}}`` (simulator parameters only)."""
    return {row: contexts.params_of(row) for row in range(len(contexts))}


class CarlContextualEnv(ContextualEnv):
    """A CARL env family's env: the CARL class and gymnasium id its spec names."""

    def __init__(
        self, *, source: CarlSource, contexts: ContextSet, max_episode_steps: int | None = None
    ) -> None:
        cls = carl_class(source.carl_class)  # imports CARL, quietly, the first time
        from carl.context.selection import StaticSelector

        base = gym.make(
            source.gym_id, max_episode_steps=max_episode_steps, disable_env_checker=True
        )
        first = next(iter(contexts.params), None)
        self.carl = cls(
            env=base,
            contexts=carl_contexts(contexts),
            obs_context_features=[first] if first else [],
            obs_context_as_dict=False,
            context_selector=StaticSelector,
        )
        super().__init__(contexts=contexts, max_episode_steps=max_episode_steps)

    def _base_observation_space(self) -> gym.spaces.Space:
        return self.carl.base_observation_space

    def _base_action_space(self) -> gym.spaces.Space:
        return self.carl.action_space

    def _reset_base(self, row: int, seed: int | None) -> np.ndarray:
        if self.carl.context_id != row:
            # CARL applies the context to the simulator (its setter is untyped: mypy sees a
            # read-only property).
            self.carl.context_id = row  # type: ignore[misc]
        obs, _ = self.carl.reset(seed=seed)
        return obs[OBS]

    def _step_base(self, action: Any) -> tuple[np.ndarray, float, bool, bool]:
        obs, reward, terminated, truncated, _ = self.carl.step(action)
        return obs[OBS], float(reward), terminated, truncated

    @property
    def simulator(self) -> gym.Env:
        """The unwrapped gymnasium simulator (for tests and inspection)."""
        return self.carl.env.unwrapped
