"""Contextual asset allocation: OR-Gym's PortfolioOptEnv (old gym API) on the gymnasium API.

The context ``[initial_cash, buy_1, sell_1, buy_2, sell_2, buy_3, sell_3]`` really sets the
simulator's starting cash and proportional fees (OR-Gym's constructor ignores its kwargs, so
they are assigned on the instance before every reset). Prices follow the paper's trends
(Section V-C): stock 1's expected price rises, stock 2's is flat, stock 3's falls, each plus
Gaussian white noise. Actions (shares to buy > 0 / sell < 0 per stock) are clipped to the
action space, so out-of-range actions never crash an episode. The reward is OR-Gym's: the
final wealth (cash + holdings at market price) at the last period, 0 before.
"""

from __future__ import annotations

import contextlib
import io
from typing import Any

import gymnasium as gym
import numpy as np

from ctxtree.envs.base import ContextualEnv
from ctxtree.envs.contexts import ContextSet
from ctxtree.families.asset_allocation import SPEC

# OR-Gym imports the old ``gym`` package, which prints an "unmaintained" banner on import;
# ctxtree only uses OR-Gym's simulator (wrapped on gymnasium below), so the banner is noise.
with contextlib.redirect_stderr(io.StringIO()):
    from or_gym.envs.finance.portfolio_opt import PortfolioOptEnv

PERIODS = 10
START_PRICE = 10.0
PRICE_NOISE_STD = 0.5
# Expected price per period: rising, flat, falling (the paper's three trends).
PRICE_MEANS = np.stack(
    [
        START_PRICE + 1.0 * np.arange(PERIODS),
        np.full(PERIODS, START_PRICE),
        START_PRICE - 0.8 * np.arange(PERIODS),
    ]
)
MAX_TRADE = 2000.0


class AssetAllocationContextEnv(ContextualEnv):
    """Three stocks and cash over 10 periods; the context sets cash and the six fees."""

    def __init__(self, *, contexts: ContextSet, max_episode_steps: int | None = None) -> None:
        if max_episode_steps not in (None, PERIODS):
            raise ValueError(f"asset allocation has a fixed horizon of {PERIODS} periods")
        self.sim = PortfolioOptEnv()
        self.sim.step_limit = PERIODS
        self.sim.asset_price_means = PRICE_MEANS.copy()
        self.sim.asset_price_var = np.full(PRICE_MEANS.shape, PRICE_NOISE_STD)
        super().__init__(contexts=contexts, max_episode_steps=PERIODS)

    def _base_observation_space(self) -> gym.spaces.Space:
        # [cash, price_1..3, holdings_1..3]: all non-negative (OR-Gym never lets them go below 0).
        return gym.spaces.Box(0.0, np.inf, shape=(7,), dtype=np.float32)

    def _base_action_space(self) -> gym.spaces.Space:
        return gym.spaces.Box(-MAX_TRADE, MAX_TRADE, shape=(3,), dtype=np.float32)

    def _apply(self, params: dict[str, float]) -> None:
        sim = self.sim
        value = {name: params.get(name, spec.default) for name, spec in SPEC.parameters.items()}
        sim.initial_cash = value["initial_cash"]
        sim.buy_cost = np.array([value[f"buy_{i}"] for i in (1, 2, 3)])
        sim.sell_cost = np.array([value[f"sell_{i}"] for i in (1, 2, 3)])

    def _reset_base(self, row: int, seed: int | None) -> np.ndarray:
        if seed is not None:
            self.sim.seed(seed)
        elif not hasattr(self, "_seeded"):
            self.sim.seed(int(self.np_random.integers(2**31)))
        self._seeded = True
        self._apply(self.contexts.params_of(row))
        return self.sim.reset()

    def _step_base(self, action: Any) -> tuple[np.ndarray, float, bool, bool]:
        a = np.clip(np.nan_to_num(np.asarray(action, dtype=np.float32)), -MAX_TRADE, MAX_TRADE)
        state, reward, done, _ = self.sim.step(a.reshape(3))
        return state, float(reward), bool(done), False
