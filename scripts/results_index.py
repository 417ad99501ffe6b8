"""Write docs/results/README.md: the answer first, then one line per job and algorithm.

    python scripts/results_index.py [docs/results]

Reads ``<job>/results_train.csv``, ``<job>/cells_train.csv`` and ``<job>/RUN.md`` of every
job directory; the numbers are the reports' own (means over training seeds, paired protocol
unless marked). The answer: ``summary.png`` (algo1 - fair F1 base per setting, the 95%
interval over seeds, each seed a dot, significant wins and losses counted) and, per tree
variant, the interquartile mean over settings and seeds of that difference normalised by the
setting's spread of method means (over all its variants' runs), with rliable's
stratified-bootstrap 95% interval (``ctxtree.statistics.stratified_bootstrap_iqm``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

from ctxtree.experiments import answer, plots
from ctxtree.statistics import interval_over_seeds, stratified_bootstrap_iqm

HEAD = (
    "| job | alg | seeds | env steps / policy | algo1 | base | base F1 | oracle F1 "
    "| base fair F1 | algo1 - base fair F1 [95% over seeds] | seeds above / below base fair F1 "
    "(paired p < 0.05) | critic share | clustering share "
    "| algo1 - oracle F1 | ARI algo1 / direct | undone children's env steps / tree's | run |"
)
COLUMNS = HEAD.count("|") - 1
CANNOT_DISCRIMINATE = {"transformation-acrobot", "dummy-cartpole", "transformation-cartpole"}
"""Settings that cannot tell methods apart: a parameter with no effect (LINK_LENGTH_2), or
every F1 method at the 200-step cap; kept for the paper's tables, left out of the aggregate."""
FRESH_VARIANTS = ("fresh", "paper-fresh", "probe-fresh")
"""The runs on fresh seeds, each a column of "The default tree on fresh seeds"."""
VARIANTS = (
    "-paper-fresh",
    "-probe-fresh",
    "-earned",
    "-pooled",
    "-spread",
    "-late",
    "-matched",
    "-best",
    "-fresh",
    "-noprune",
)


def _diff(r: pd.DataFrame, m: str) -> str:
    """algo1 - method with its interval over seeds."""
    if m not in r.index or pd.isna(r.loc[m, "diff"]):
        return "-"
    lo, hi = r.loc[m, "diff_low"], r.loc[m, "diff_high"]
    ci = "" if pd.isna(lo) else f" [{lo:,.1f}, {hi:,.1f}]"
    return f"{r.loc[m, 'diff']:,.1f}{ci}"


def _wins_losses(cells: pd.DataFrame | None, algo: str, method: str) -> str:
    """Seeds where algo1 is significantly above / below ``method`` (paired p < 0.05)."""
    if cells is None:
        return "-"
    c = cells[(cells["algorithm"] == algo) & (cells["method"] == method)]
    if c.empty or c["p_paired"].isna().all():
        return "-"
    significant = c["p_paired"] < 0.05
    up, down = (
        int((significant & (c["diff"] > 0)).sum()),
        int((significant & (c["diff"] < 0)).sum()),
    )
    return f"{up} / {down} of {len(c)}"


def _undone(job_dir: Path, algo: str) -> str:
    """Env steps of children judged and undone (and of continuations that act for no
    context), over all the tree's, summed over seeds."""
    path = job_dir / "tree_spend.csv"
    if not path.exists():
        return "-"
    spend = pd.read_csv(path)
    spend = spend[spend["cell"].str.startswith(f"{algo}-")]
    if spend.empty or spend["tree_env_steps"].sum() == 0:
        return "-"
    share = spend["undone_env_steps"].sum() / spend["tree_env_steps"].sum()
    text = f"{spend['undone_env_steps'].sum():,} ({share:.0%})"
    unused = spend.get("unused_continuation_env_steps", pd.Series(dtype=int)).sum()
    if unused:  # spare continuations, and those of splits whose children were all kept
        text += f" + {unused:,} ({unused / spend['tree_env_steps'].sum():.0%}) unused continuations"
    return text


def _row(job_dir: Path, algo: str, g: pd.DataFrame, run: str, cells: pd.DataFrame | None) -> str:
    """One line: values, the compute- and critic-matched verdict and the gain's shares."""
    r = g.set_index("method")

    def val(m: str) -> str:
        return f"{r.loc[m, 'value']:,.1f}" if m in r.index else "-"

    critic = clustering = "-"
    if {"base", "base-f1"} <= set(r.index):
        total, rest = r.loc["base", "diff"], r.loc["base-f1", "diff"]
        critic, clustering = f"{total - rest:,.1f}", f"{rest:,.1f}"
    direct = next((m for m in ("direct", "direct-f1") if m in r.index), None)
    ari = f"{r.loc['algo1', 'ari']:.2f}" + (f" / {r.loc[direct, 'ari']:.2f}" if direct else "")
    row = [job_dir.name, algo, str(int(r.loc["algo1", "seeds"]))]
    base = next(m for m in ("base", "base-f1") if m in r.index)  # an earned run has F1 only
    row += [f"{int(r.loc[base, 'env_steps']):,}"]
    row += [val(m) for m in ("algo1", "base", "base-f1", "oracle-f1", "base_fair-f1")]
    row += [_diff(r, "base_fair-f1"), _wins_losses(cells, algo, "base_fair-f1")]
    row += [critic, clustering, _diff(r, "oracle-f1"), ari, _undone(job_dir, algo), run]
    return "| " + " | ".join(row) + " |"


def run_line(job_dir: Path) -> str:
    """How the job's report was made, in one line: RUN.md's exit status and wall time."""
    path = job_dir / "RUN.md"
    lines = path.read_text().strip().splitlines() if path.exists() else [""]
    return next((line for line in lines if line.startswith("exit status")), lines[-1])


def setting_and_variant(job: str) -> tuple[str, str]:
    """(setting, tree variant): ``dummy-pendulum-earned`` -> (dummy-pendulum, earned)."""
    for suffix in VARIANTS:
        if job.endswith(suffix):
            return job.removesuffix(suffix), suffix[1:]
    return job, "paper"


def _spreads(jobs: list[Path]) -> dict[tuple[str, str], float]:
    """(setting, algorithm) -> the spread of its method means over every variant's run, so
    that each variant of a setting is scaled alike (an earned run trains fewer methods)."""
    means = [
        pd.read_csv(j / "results_train.csv").assign(setting=setting_and_variant(j.name)[0])
        for j in jobs
    ]
    values = pd.concat(means).groupby(["setting", "algorithm"])["value"]
    return {key: float(v.max() - v.min()) for key, v in values}


def answer_lines(root: Path, jobs: list[Path]) -> list[str]:
    """The summary plot and, per tree variant, the normalised IQM over settings and seeds,
    beside the paper tree's on the same settings where a variant ran on fewer of them or on
    other seeds."""
    rows, runs = [], {}
    seeds: dict[tuple[str, str, str], frozenset[int]] = {}
    spreads = _spreads(jobs) if jobs else {}
    for job_dir in jobs:
        cells = pd.read_csv(job_dir / "cells_train.csv")
        for algo in cells["algorithm"].unique():
            d = next((x for x in answer.differences(cells, algo) if x.method == "algo1"), None)
            if d is None:
                continue
            rows.append((f"{job_dir.name} ({algo})", [d]))
            setting, variant = setting_and_variant(job_dir.name)
            spread = spreads.get((setting, algo), 0.0)
            if setting not in CANNOT_DISCRIMINATE and spread > 0:
                task = [x / spread for x in d.per_seed]
                runs.setdefault(variant, {})[(setting, algo)] = task
                seeds[(variant, setting, algo)] = frozenset(cells["seed"])
    if not rows:
        return []
    plots.difference_plot(rows, root / "summary.png", title="algo1 - fair F1 base, per setting")
    lines = ["## The answer first", "", "![algo1 - fair F1 base per setting](summary.png)", ""]
    paper = runs.get("paper", {})
    for variant, tasks in sorted(runs.items()):
        agg = stratified_bootstrap_iqm(list(tasks.values()))
        line = (
            f"- **{variant} tree**: IQM of (algo1 - fair F1 base) / the setting's spread of "
            f"method means = {agg.value:+.3f} [{agg.low:+.3f}, {agg.high:+.3f}] (stratified "
            f"bootstrap, {_settings(agg.n_tasks)} that can discriminate, {agg.n_runs} runs)"
        )
        same = [paper[k] for k in tasks if k in paper]
        other = any(seeds[(variant, *k)] != seeds[("paper", *k)] for k in tasks if k in paper)
        if variant != "paper" and same and (len(same) < len(paper) or other):
            ref = stratified_bootstrap_iqm(same)
            line += (
                f"; the paper tree on the same {_settings(ref.n_tasks)}"
                f"{', other training seeds' if other else ''}: {ref.value:+.3f} "
                f"[{ref.low:+.3f}, {ref.high:+.3f}]"
            )
        lines.append(line)
    return [*lines, ""]


def _settings(n: int) -> str:
    return f"{n} setting" if n == 1 else f"{n} settings"


def _verdict(cells: pd.DataFrame | None, algo: str) -> str:
    """algo1 - fair F1 base over the seeds of ``cells``: mean [95%], wins / losses of n."""
    d = (
        None
        if cells is None
        else next((x for x in answer.differences(cells, algo) if x.method == "algo1"), None)
    )
    if d is None:
        return "-"
    ci = "" if pd.isna(d.low) else f" [{d.low:,.1f}, {d.high:,.1f}]"
    return f"{d.mean:,.1f}{ci}, {d.wins} / {d.losses} of {len(d.per_seed)}"


def _fresh_rows(setting: str, by: dict[tuple[str, str], Path]) -> list[str]:
    """One setting's rows of "The default tree on fresh seeds", one per algorithm."""
    best = _cells(by.get((setting, "best")))
    runs = {v: _cells(by.get((setting, v))) for v in FRESH_VARIANTS}
    fresh = runs["fresh"]
    disjoint = best is not None and fresh is not None
    disjoint = disjoint and not set(best["seed"]) & set(fresh["seed"])
    both = pd.concat([best, fresh]) if disjoint else None
    ran = [r for r in runs.values() if r is not None]
    rows = []
    for algo in sorted({a for r in ran for a in r["algorithm"].unique()}):
        cols = [_verdict(best, algo), _ran(runs["fresh"], algo), _verdict(both, algo)]
        cols += [_ran(runs["paper-fresh"], algo), _ran(runs["probe-fresh"], algo)]
        rows.append(f"| {setting} | {algo} | " + " | ".join(cols) + " |")
    return rows


def _cells(job_dir: Path | None) -> pd.DataFrame | None:
    return None if job_dir is None else pd.read_csv(job_dir / "cells_train.csv")


def _ran(cells: pd.DataFrame | None, algo: str) -> str:
    return "not run" if cells is None else _verdict(cells, algo)


def default_lines(jobs: list[Path]) -> list[str]:
    """The default tree per setting: its replay on the seeds its rule was chosen on
    (``<job>-best``), its real runs on fresh seeds (``<job>-fresh``), both together, and the
    paper's tree and the probed tree on the fresh seeds (``<job>-paper-fresh``,
    ``<job>-probe-fresh``), each where it ran."""
    by = {setting_and_variant(j.name): j for j in jobs}
    settings = sorted({s for s, v in by if v in FRESH_VARIANTS})
    rows = [row for setting in settings for row in _fresh_rows(setting, by)]
    seeds: dict[str, set[int]] = {"best": set(), "fresh": set()}
    for (setting, variant), job_dir in by.items():
        if variant in FRESH_VARIANTS or (variant == "best" and setting in settings):
            key = "best" if variant == "best" else "fresh"
            seeds[key] |= set(pd.read_csv(job_dir / "cells_train.csv")["seed"])
    if not rows:
        return []
    named = {k: ", ".join(str(s) for s in sorted(v)) or "none" for k, v in seeds.items()}
    return [
        "## The default tree on fresh seeds",
        "",
        "algo1 - fair F1 base [95% over seeds], seeds significantly above / below it of n. "
        f"Replayed (`<job>-best`, seeds {named['best']}): the matched run's trees judged "
        "again under the matched tree's rule (the default from 2026-12-21 to 2026-12-24), "
        "which was chosen on five of these settings' seeds. "
        f"Fresh (`<job>-fresh`, seeds {named['fresh']}): that tree trained for real; "
        "no default was chosen on them. The paper tree, fresh (`<job>-paper-fresh`): the "
        "paper's tree trained on the same fresh seeds, against its own fair F1 base; the "
        "probed tree, fresh (`<job>-probe-fresh`): children that start as the parent "
        "continued, each split probed at a quarter of their budget (`tree.probe_at`), "
        "likewise; the default since 2026-12-24, by a rule set before its last runs.",
        "",
        "| setting | alg | replayed | fresh | both | the paper tree, fresh "
        "| the probed tree, fresh |",
        "|---|---|---|---|---|---|---|",
        *rows,
        "",
    ]


def _algo1(job_dir: Path) -> pd.Series:
    """Per (algorithm, seed): algo1's value on the paired protocol."""
    cells = pd.read_csv(job_dir / "cells_train.csv")
    return cells[cells["method"] == "algo1"].set_index(["algorithm", "seed"])["value"]


def _env_steps(job_dir: Path, algo: str) -> float:
    """algo1's env steps (mean over seeds) in ``job_dir``'s run of ``algo``."""
    df = pd.read_csv(job_dir / "results_train.csv")
    return float(df[(df["algorithm"] == algo) & (df["method"] == "algo1")]["env_steps"].iloc[0])


def variant_lines(jobs: list[Path]) -> list[str]:
    """Each tree variant's algo1 against the paper tree's on the same training seeds.

    Not compute-matched (the variants spend different env steps; the table above holds each
    against its own fair base): it says which tree a user gets more from on one seed's run.
    """
    paper = {j.name: j for j in jobs if setting_and_variant(j.name)[1] == "paper"}
    rows = []
    for job_dir in jobs:
        setting, variant = setting_and_variant(job_dir.name)
        if variant == "paper" or setting not in paper:
            continue
        mine, theirs = _algo1(job_dir), _algo1(paper[setting])
        for algo in mine.index.get_level_values("algorithm").unique():
            if algo not in theirs.index.get_level_values("algorithm"):
                continue
            common = mine.loc[algo].index.intersection(theirs.loc[algo].index)
            if common.empty:
                continue
            diffs = mine.loc[algo].loc[common] - theirs.loc[algo].loc[common]
            mean, low, high = interval_over_seeds(diffs.tolist())
            steps = _env_steps(job_dir, algo) / _env_steps(paper[setting], algo)
            rows.append(
                f"| {setting} | {algo} | {variant} | {len(common)} | {mean:,.1f} "
                f"[{low:,.1f}, {high:,.1f}] | {int((diffs > 0).sum())} / "
                f"{int((diffs < 0).sum())} | {steps:.2f} |"
            )
    if not rows:
        return []
    head = [
        "## Tree variants against the paper's tree, same training seeds",
        "",
        "Not compute-matched: the variants spend other env steps (last column). Seeds "
        "higher / lower count point differences, not tests.",
        "",
        "| setting | alg | variant | seeds | variant algo1 - paper algo1 [95% over seeds] "
        "| seeds higher / lower | algo1 env steps, variant / paper |",
        "|---|---|---|---|---|---|---|",
    ]
    return [*head, *sorted(rows)]


def main(root: Path) -> None:
    lines = [
        "# Results: the paper's seven settings on this machine",
        "",
        "Generated by `python scripts/results_index.py` from each job's report "
        "(`<job>/report.md`); values are mean returns over training seeds, paired "
        "protocol on the training contexts. *base fair F1* is one policy with the F1 "
        "critic and the tree's total env steps (the compute- and critic-matched base); "
        "*critic share* = base F1 - base, *clustering share* = algo1 - base F1 (their sum "
        "is algo1 - base). *Seeds above / below* counts the training seeds where algo1 is "
        "significantly above and significantly below the fair base (paired test, p < 0.05), "
        "separately: the rest are ties.",
        "",
    ]
    jobs = [
        p
        for p in sorted(root.iterdir())
        if (p / "cells_train.csv").exists()
        and "algo1" in set(pd.read_csv(p / "results_train.csv")["method"])  # not a pilot
    ]
    lines += [*answer_lines(root, jobs), *default_lines(jobs), HEAD, "|" + "---|" * COLUMNS]
    for job_dir in jobs:
        df = pd.read_csv(job_dir / "results_train.csv")
        run = run_line(job_dir)
        cells_csv = job_dir / "cells_train.csv"
        cells = pd.read_csv(cells_csv) if cells_csv.exists() else None
        for algo, g in df.groupby("algorithm", sort=False):
            lines.append(_row(job_dir, algo, g, run.replace("|", "/"), cells))
    lines += ["", *variant_lines(jobs)]
    out = root / "README.md"
    text = out.read_text() if out.exists() else ""
    notes = text[text.index("<!-- notes -->") :] if "<!-- notes -->" in text else "<!-- notes -->\n"
    out.write_text("\n".join(lines) + "\n\n" + notes)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "docs/results"))
