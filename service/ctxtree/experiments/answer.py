"""The answer first: each method's difference from the fair F1 base over seeds, with
algo1's significant wins and losses per seed counted apart.

The fair base (``base_fair-f1``) is one F1 policy with the tree's total env steps: the
compute- and critic-matched alternative to the tree. Per method and seed the difference is
its paired-protocol mean return minus the fair base's on the same seed; the interval is the
95% t interval over seeds. For algo1 each seed is a significant win or loss when its paired
test against the fair base has p < 0.05 (``cells_train.csv``'s ``p_paired``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ctxtree.experiments.methods import ordered
from ctxtree.statistics import interval_over_seeds

FAIR_BASE = "base_fair-f1"
SIGNIFICANT = 0.05


@dataclass(frozen=True)
class Difference:
    """One method's difference from the fair base over seeds."""

    method: str
    mean: float
    low: float
    high: float
    per_seed: tuple[float, ...]
    wins: int | None
    """Seeds significantly above the fair base (algo1 only; None for the others)."""
    losses: int | None

    @property
    def verdict(self) -> str:
        """above / below / level: where the interval over seeds lies against 0."""
        if np.isnan(self.low):
            return "one seed"
        return "above" if self.low > 0 else "below" if self.high < 0 else "level"


def differences(cells: pd.DataFrame, algorithm: str) -> list[Difference]:
    """Every method's difference from the fair base for one algorithm (empty without it)."""
    c = cells[cells["algorithm"] == algorithm]
    base = c[c["method"] == FAIR_BASE].set_index("seed")["value"]
    if base.empty:
        return []
    out = []
    for method in ordered(set(c["method"]) - {FAIR_BASE}):
        m = c[c["method"] == method].set_index("seed")
        seeds = sorted(set(m.index) & set(base.index))
        d = [float(m.loc[s, "value"] - base.loc[s]) for s in seeds]
        wins = losses = None
        if method == "algo1":
            vs = c[(c["method"] == FAIR_BASE) & c["p_paired"].notna()]  # diff = algo1 - base
            significant = vs["p_paired"] < SIGNIFICANT
            wins = int((significant & (vs["diff"] > 0)).sum())
            losses = int((significant & (vs["diff"] < 0)).sum())
        mean, low, high = interval_over_seeds(d)
        out.append(Difference(method, mean, low, high, tuple(d), wins, losses))
    return out


def answer_line(diffs: list[Difference]) -> str:
    """One sentence: algo1 against the fair base, with its per-seed wins and losses."""
    algo1 = next((d for d in diffs if d.method == "algo1"), None)
    if algo1 is None:
        return "No Algorithm 1 in this comparison."
    interval = "" if np.isnan(algo1.low) else f" [{algo1.low:,.1f}, {algo1.high:,.1f}]"
    return (
        f"**algo1 - fair F1 base: {algo1.mean:,.1f}{interval}** (95% over "
        f"{len(algo1.per_seed)} seeds: {algo1.verdict}); significantly above in "
        f"{algo1.wins} and below in {algo1.losses} of {len(algo1.per_seed)} seeds."
    )
