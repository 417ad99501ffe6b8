"""Statistics of an experiment's stored episodes: the paper's tables, paired and per group.

Everything here is computed from the cell tables (``cells/*/episodes.parquet`` ...), so a
report can be rebuilt at any time without training or playing an episode.

Across seeds, a method's value is the mean of its per-seed values with a t interval (n - 1
degrees of freedom); with one seed there is no interval and the report says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ctxtree.experiments.methods import ordered
from ctxtree.run_dir import JOB_FILE, RunDir
from ctxtree.statistics import (
    Estimate,
    cluster_quality,
    composite_value,
    interval_over_seeds,
    mean_se,
    paired_comparison,
    welch_from_estimates,
)

REFERENCE = "algo1"


@dataclass
class ExperimentData:
    """An experiment's stored tables, concatenated over its finished cells."""

    run_dir: str
    job: dict
    episodes: pd.DataFrame
    clusters: pd.DataFrame
    methods: pd.DataFrame
    cells: list[str]


def load_experiment(run_dir: str) -> ExperimentData:
    """Read every finished cell of an experiment run directory.

    Raises:
        FileNotFoundError: no job.json, or no finished cell yet.
    """
    run = RunDir(run_dir)
    if not run.exists(JOB_FILE):
        raise FileNotFoundError(f"{run_dir}: no {JOB_FILE} (not a ctxtree run directory)")
    job = run.read_json(JOB_FILE)["job"]
    cells = [c for c in run.cell_names() if run.cell_done(c)]
    if not cells:
        raise FileNotFoundError(f"{run_dir}: no finished experiment cell yet")
    frames: dict[str, list[pd.DataFrame]] = {t: [] for t in ("episodes", "clusters", "methods")}
    for cell in cells:
        cs = run.cell(cell)
        for t in frames:
            frames[t].append(cs.read_table(f"{t}.parquet").to_pandas())
    tables = {t: pd.concat(parts, ignore_index=True) for t, parts in frames.items()}
    return ExperimentData(run_dir=run_dir, job=job, cells=cells, **tables)


def paper_estimate(ep: pd.DataFrame, cl: pd.DataFrame) -> Estimate:
    """The paper's composite of one method/cell/split: size-weighted policy values."""
    sizes = cl.groupby("policy").size()
    per = {k: mean_se(g["return"].to_numpy()) for k, g in ep.groupby("policy")}
    keys = [k for k in per if k in sizes.index]
    return composite_value([per[k] for k in keys], [int(sizes[k]) for k in keys])


def cell_rows(data: ExperimentData, split: str = "train") -> pd.DataFrame:
    """One row per (algorithm, seed, method): both protocols and tests against algo1."""
    rows = []
    ep_all = data.episodes[data.episodes["split"] == split]
    cl_all = data.clusters[data.clusters["split"] == split]
    for (algo, seed), ep in ep_all.groupby(["algorithm", "seed"]):
        cl = cl_all[(cl_all["algorithm"] == algo) & (cl_all["seed"] == seed)]
        paired = ep[ep["protocol"] == "paired"]
        paper = ep[ep["protocol"] == "paper"]
        ref = _paired_returns(paired, REFERENCE)
        ref_paper = _paper_of(paper, cl, REFERENCE)
        for method in ordered(ep["method"].unique()):
            r = _paired_returns(paired, method)
            if r is None:
                continue
            est, pe = mean_se(r), _paper_of(paper, cl, method)
            row = {"algorithm": algo, "seed": int(seed), "method": method}
            row |= {"value": est.value, "se": est.se, "paper_value": pe[0].value}
            row |= {
                "paper_se": pe[0].se,
                "n_policies": cl[cl["method"] == method]["policy"].nunique(),
            }
            if ref is not None and method != REFERENCE:
                cmp = paired_comparison(ref, r, seed=int(seed))
                row |= {"diff": cmp.mean_difference, "diff_low": cmp.ci_low}
                row |= {"diff_high": cmp.ci_high, "p_paired": cmp.p_value}
                row["p_welch"] = welch_from_estimates(ref_paper[0], ref_paper[1], *pe)
            rows.append(row | _quality(cl[cl["method"] == method]))
    return pd.DataFrame(rows)


def _paired_returns(paired: pd.DataFrame, method: str) -> np.ndarray | None:
    """A method's paired returns in the common episode order (episode seed identifies it)."""
    part = paired[paired["method"] == method]
    if part.empty:
        return None
    return part.sort_values(["context_id", "episode_seed"])["return"].to_numpy()


def _paper_of(paper: pd.DataFrame, cl: pd.DataFrame, method: str) -> tuple[Estimate, int]:
    ep = paper[paper["method"] == method]
    if ep.empty:
        return Estimate(float("nan"), float("nan")), 0
    return paper_estimate(ep, cl[cl["method"] == method]), len(ep)


def _quality(cl: pd.DataFrame) -> dict[str, float]:
    if cl.empty or cl["group"].isna().any():
        return {"ari": float("nan"), "nmi": float("nan"), "pearson": float("nan")}
    q = cluster_quality(cl["policy"].to_numpy(), cl["group"].to_numpy())
    return {"ari": q.ari, "nmi": q.nmi, "pearson": q.pearson}


def summary_table(data: ExperimentData, split: str = "train") -> pd.DataFrame:
    """One row per (algorithm, method), aggregated over seeds (the paper's table layout)."""
    cells = cell_rows(data, split)
    budget = data.methods.groupby(["algorithm", "method"])[["env_steps", "wall_s"]].mean()
    rows = []
    for (algo, method), g in cells.groupby(["algorithm", "method"], sort=False):
        value, low, high = interval_over_seeds(g["value"].tolist())
        row = {"algorithm": algo, "method": method, "seeds": len(g), "value": value}
        row |= {"seed_low": low, "seed_high": high, "se": float(g["se"].mean())}
        row |= {"paper_value": float(g["paper_value"].mean())}
        row |= {"paper_se": float(g["paper_se"].mean())}
        if "diff" in g and g["diff"].notna().any():
            diff, dlow, dhigh = interval_over_seeds(g["diff"].tolist())
            if len(g) == 1:
                dlow, dhigh = float(g["diff_low"].iloc[0]), float(g["diff_high"].iloc[0])
            row |= {"diff": diff, "diff_low": dlow, "diff_high": dhigh}
            row |= {"p_paired": _fmt_ps(g["p_paired"]), "p_welch": _fmt_ps(g["p_welch"])}
            row |= _wins_and_losses(g)
        for q in ("n_policies", "ari", "nmi", "pearson"):
            row[q] = float(g[q].mean())
        row |= {"env_steps": float(budget.loc[(algo, method), "env_steps"])}
        row |= {"wall_s": float(budget.loc[(algo, method), "wall_s"])}
        rows.append(row)
    return pd.DataFrame(rows)


def _wins_and_losses(g: pd.DataFrame) -> dict[str, int]:
    """Seeds where algo1 is significantly above (wins) and below (losses) the method, p <
    0.05, by the paired test and by the paper's Welch test; the rest are ties."""
    out = {}
    for protocol, p in (("paired", g["p_paired"]), ("paper", g["p_welch"])):
        significant = p < 0.05
        out[f"algo1_wins_{protocol}"] = int((significant & (g["diff"] > 0)).sum())
        out[f"algo1_losses_{protocol}"] = int((significant & (g["diff"] < 0)).sum())
    return out


def _fmt_ps(ps: pd.Series) -> str:
    """Per-seed p-values, in seed order, as one readable cell."""
    return ", ".join("<1e-4" if p < 1e-4 else f"{p:.4f}" for p in ps)


def group_table(data: ExperimentData, split: str = "train") -> pd.DataFrame:
    """Paired-protocol mean return per (algorithm, method, true group), averaged over seeds."""
    ep = data.episodes[(data.episodes["split"] == split) & (data.episodes["protocol"] == "paired")]
    key = "group" if ep["group"].notna().all() else "policy"
    per_seed = ep.groupby(["algorithm", "method", key, "seed"])["return"].mean().reset_index()
    table = per_seed.groupby(["algorithm", "method", key])["return"].mean().unstack(key)
    table = table.reset_index()
    rank = {m: i for i, m in enumerate(ordered(table["method"]))}
    return table.sort_values(
        ["algorithm", "method"],
        key=lambda c: c.map(rank) if c.name == "method" else c,
        kind="stable",
    ).reset_index(drop=True)
