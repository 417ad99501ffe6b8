"""Human-readable one-screen summaries of a job (what ``ctxtree validate`` prints)."""

from __future__ import annotations

from ctxtree.config import JobConfig, RangeSpec
from ctxtree.families import family_spec
from ctxtree.provenance import resolved_lines, resolved_settings, settings_hash

CHILDREN_START = {
    "continue": "as the parent continued",
    "scratch": "from scratch",
    "parent": "from the parent's weights",
}
"""How ``tree.init`` reads in the summary."""


def _dist(spec: RangeSpec) -> str:
    first, last = spec.ids
    if spec.dist == "normal":
        law = f"N({spec.mean:g}, {spec.std:g})"
    elif spec.dist == "uniform":
        law = f"U({spec.low:g}, {spec.high:g})"
    else:
        law = f"{spec.value:g}"
    return f"{first}-{last}: {law}"


def hyperparameter_lines(job: JobConfig) -> list[str]:
    """The resolved hyperparameters of each algorithm the job trains (defaults filled in)."""
    return resolved_lines(resolved_settings(job))


def job_summary(job: JobConfig) -> str:
    """Job name, env, context features with their laws, transformations, groups, training."""
    t = job.training
    lines = [
        f"job        {job.name}  (config hash {settings_hash(job)}, resolved settings included)",
        f"env        {job.env.family}"
        + f", max {job.env.max_episode_steps or family_spec(job.env.family).episode_steps} steps"
        + f" ({family_spec(job.env.family).summary})",
        *_context_lines(job),
        f"training   {t.algorithm}, {t.env_steps} env steps per policy, critic {t.architecture},"
        f" seed {t.seed}",
        *_tree_lines(job),
        *hyperparameter_lines(job),
        *_experiment_lines(job),
    ]
    if job.tracking is not None:
        track = job.tracking
        where, project = track.uri or "its default", track.project or job.name
        lines.append(f"tracking   {track.logger} ({where}), project {project}")
    return "\n".join(lines)


def _context_lines(job: JobConfig) -> list[str]:
    """The context set: its features with their laws, transformations, fixed values, groups."""
    c = job.contexts
    lines = [f"contexts   N = {c.n}, seed {c.seed}, {len(c.features)} observed features"]
    for f in c.features:
        target = f" -> {f.target}" if f.target else ""
        laws = "; ".join(_dist(r) for r in f.ranges)
        lines.append(f"  {f.name:<14} {f.kind:<14}{target:<18} {laws}")
    for tr in c.transformations:
        combo = " ".join(f"{coef:+g}*{name}" for name, coef in tr.terms.items())
        lines.append(f"  {tr.param} = {tr.bias:g} {combo}")
    for name, value in c.fixed.items():
        lines.append(f"  {name} = {value:g} (fixed)")
    if c.groups:
        sizes: dict[str, int] = {}
        for g in c.groups:
            sizes[g.label] = sizes.get(g.label, 0) + g.ids[1] - g.ids[0] + 1
        groups = ", ".join(f"{label} ({size})" for label, size in sizes.items())
        lines.append(f"groups     {groups}")
    return lines


def _tree_lines(job: JobConfig) -> list[str]:
    """The tree's split rule and budget, and how a split is judged."""
    tree = job.tree
    lines = [
        f"tree       rule {tree.rule}, max depth {tree.max_depth}, budget {tree.budget}"
        + (f" (floor {tree.min_node_steps})" if tree.budget == "proportional" else "")
        + f", min cluster {tree.min_cluster_size}, clustering {job.clustering.method}"
        f" ({job.clustering.metric} metric), "
        + (
            f"prune on ({tree.prune_episodes} episodes per child, p < {tree.prune_alpha})"
            if tree.prune
            else "prune off"
        )
    ]
    if tree.prune:
        lines.append(
            f"judgement  against the "
            f"{_alternative(tree.judge_against, tree.continuations)} after {tree.judge_at:g} of "
            f"each child's budget"
            + ("" if tree.probe_at is None else f" (probed at {tree.probe_at:g})")
            + f", children kept when {tree.keep_child}, undo {tree.undo}, "
            f"net gain by its {tree.net_gain_test}"
            + (" above the continuations' spread" if tree.noise_margin == "spread" else "")
            + f", children start {CHILDREN_START[tree.init]}"
        )
    return lines


def _experiment_lines(job: JobConfig) -> list[str]:
    """The experiment's methods, cells and evaluation, if the job has one."""
    if job.experiment is None:
        return []
    from ctxtree.experiments.runner import cells_of, methods_of

    e = job.experiment
    return [
        f"experiment {', '.join(methods_of(job))}; {len(cells_of(job))} cell(s): "
        + ", ".join(c.name for c in cells_of(job)),
        f"           {e.episodes} paired episodes, n_mc {e.n_mc} per policy"
        f"{', held-out contexts' if e.held_out else ''}",
    ]


def _alternative(judge_against: str, continuations: int) -> str:
    """What a split is judged against, in words."""
    if judge_against == "parent":
        return "parent as it stands"
    continued = (
        "continued parent" if continuations == 1 else f"best of {continuations} continuations"
    )
    return continued if judge_against == "continued" else f"parent or the {continued}"
