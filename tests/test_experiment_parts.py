"""Pieces of the comparison that need no training: config, overrides, quality, episode sets."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pytest
from sklearn.metrics import adjusted_rand_score, normalized_mutual_info_score

from ctxtree.config import ConfigError
from ctxtree.envs import env_config, make_env
from ctxtree.envs.contexts import ContextSet, sample_contexts
from ctxtree.experiments.curves import majority_group, node_label
from ctxtree.experiments.html_page import markdown_html, page
from ctxtree.experiments.methods import MethodName, label, ordered
from ctxtree.experiments.protocols import paper_episodes
from ctxtree.experiments.runner import cell_job, cells_of, held_out_contexts, methods_of
from ctxtree.job import load_job, parse_job
from ctxtree.statistics import cluster_quality
from ctxtree.training.rollout import Episode, run_episodes
from ctxtree.tree.node import NodeRecord, NodeStatus
from ctxtree.tree.trial import node_budget

from conftest import ALL_METHODS, JOBS, job_dict


def test_pearson_is_phi_for_two_by_two_and_zero_for_the_population_mix():
    groups = np.array(["a"] * 50 + ["b"] * 50)
    rng = np.random.default_rng(0)
    labels = np.where(rng.random(100) < 0.8, groups == "a", groups == "b").astype(int)
    q = cluster_quality(labels, groups)
    phi = abs(np.corrcoef(labels, groups == "a")[0, 1])
    assert q.pearson == pytest.approx(phi)
    assert q.ari == pytest.approx(adjusted_rand_score(groups, labels))
    assert q.nmi == pytest.approx(normalized_mutual_info_score(groups, labels))
    mixed = np.tile([0, 1], 50)  # every cluster holds half of each group
    assert cluster_quality(mixed, groups).pearson == pytest.approx(0.0, abs=1e-12)
    assert cluster_quality((groups == "b").astype(int), groups).pearson == pytest.approx(1.0)


def test_batched_episodes_return_what_one_by_one_episodes_return():
    job = load_job(JOBS / "demo-toy.yaml")
    contexts = sample_contexts(job.contexts)
    cfg = env_config(family="toy", contexts=contexts)
    episodes = [Episode(int(c), 100 + i) for i, c in enumerate(contexts.ids[:12])]

    def act(obs, ctx):
        return (obs[:, 0] + ctx[:, 1] > 4.5).astype(np.int64)

    one = run_episodes(act, make_env(cfg), episodes)
    batched = run_episodes(act, [make_env(cfg) for _ in range(5)], episodes)
    np.testing.assert_allclose(batched, one)
    assert len(set(one.tolist())) > 1  # the episodes really differ


def test_paper_episodes_draw_from_their_own_cluster_reproducibly():
    clusters = {"0.0": np.arange(0, 10), "0.1": np.arange(10, 40)}
    a = paper_episodes(clusters, n_mc=100, seed=3)
    assert a == paper_episodes(clusters, n_mc=100, seed=3)
    assert a != paper_episodes(clusters, n_mc=100, seed=4)
    for key, eps in a.items():
        assert len(eps) == 100
        assert {e.context_id for e in eps} <= set(clusters[key].tolist())


def _with_experiment(**experiment):
    data = job_dict(n=20, groups=[{"ids": [0, 9], "label": "a"}, {"ids": [10, 19], "label": "b"}])
    data["experiment"] = experiment
    return data


def test_methods_algorithms_and_seeds_make_the_cells():
    job = parse_job(_with_experiment(algorithms=["ppo", "a2c"], seeds=[0, 1, 2]))
    assert [c.name for c in cells_of(job)] == [
        f"{a}-seed{s}" for a in ("ppo", "a2c") for s in (0, 1, 2)
    ]
    assert methods_of(job) == ALL_METHODS
    one_critic = _with_experiment(methods=["algo1", "base"], baseline_architecture="f1")
    assert methods_of(parse_job(one_critic)) == ["algo1", "base-f1"]
    cj = cell_job(job, cells_of(job)[4])
    assert (cj.training.algorithm, cj.training.seed) == ("a2c", 1)
    no_groups = job_dict(n=20)
    no_groups["experiment"] = {}
    assert "oracle" not in methods_of(parse_job(no_groups))


def test_held_out_contexts_are_a_fresh_draw_with_the_same_groups():
    job = load_job(JOBS / "dummy-pendulum.yaml", overrides=["experiment={}"])
    train, held = sample_contexts(job.contexts), held_out_contexts(job)
    assert held.observed.shape == train.observed.shape
    assert not np.allclose(held.observed, train.observed)
    assert (held.groups == train.groups).all()


@pytest.mark.parametrize(
    ("experiment", "field"),
    [
        ({"methods": ["oracle"]}, "experiment.methods"),
        ({"methods": ["base_fair", "base"]}, "experiment.methods"),
        ({"seeds": [0, 0]}, "experiment.seeds"),
        ({"algorithms": ["ppo", "dqn"]}, "experiment.algorithms[1]"),
        ({"episodes": 1}, "experiment.episodes"),
        ({"n_mc": 0}, "experiment.n_mc"),
        ({"bogus": 1}, "experiment.bogus"),
        ({"baseline_architecture": "f2"}, "experiment.baseline_architecture[0]"),
        ({"baseline_architecture": ["f0", "f0"]}, "experiment.baseline_architecture"),
        ({"baseline_architecture": []}, "experiment.baseline_architecture"),
    ],
)
def test_bad_experiment_settings_name_the_field(experiment, field):
    data = job_dict(n=20)
    data["experiment"] = experiment
    with pytest.raises(ConfigError) as err:
        parse_job(data)
    assert err.value.path == field


def test_overrides_set_nested_fields_and_refuse_bad_items(tmp_path):
    job = load_job(
        JOBS / "demo-toy.yaml",
        overrides=[
            "training.env_steps=1234",
            "experiment.seeds=[1, 2]",
            "tree.budget=proportional",
        ],
    )
    assert job.training.env_steps == 1234 and job.experiment.seeds == [1, 2]
    assert node_budget(job, 10) == round(1234 * 10 / 40) and node_budget(job) == 1234
    floored = load_job(
        JOBS / "demo-toy.yaml",
        overrides=[
            "training.env_steps=1000",
            "tree.budget=proportional",
            "tree.min_node_steps=400",
        ],
    )
    assert [node_budget(floored, n) for n in (4, 20, 40)] == [400, 500, 1000]
    with pytest.raises(ConfigError) as err:
        load_job(
            JOBS / "demo-toy.yaml",
            overrides=["training.env_steps=1000", "tree.min_node_steps=1001"],
        )
    assert err.value.path == "tree.min_node_steps"
    for bad, path in [("nokey", "--set"), ("=3", "--set"), ("name.x=1", "name")]:
        with pytest.raises(ConfigError) as err:
            load_job(JOBS / "demo-toy.yaml", overrides=[bad])
        assert err.value.path == path
    with pytest.raises(ConfigError) as err:
        load_job(JOBS / "demo-toy.yaml", overrides=["training.env_steps=-5"])
    assert err.value.path == "training.env_steps"


def test_method_names_carry_the_critic_and_sort_as_tables_list_them():
    assert MethodName.parse("base_fair-f1") == MethodName("base_fair", "f1")
    assert MethodName.parse("algo1").critic == "f1"
    assert MethodName.of("base", "f0").name == "base"
    assert label("oracle-f1") == "oracle composite with F1 critic"
    assert ordered(["base_fair", "base-f1", "algo1", "base", "oracle-f1"]) == [
        "algo1",
        "base",
        "base-f1",
        "oracle-f1",
        "base_fair",
    ]
    with pytest.raises(ValueError, match="not a method name"):
        MethodName.parse("base-f2")


def test_nodes_are_named_by_what_they_hold_root_size_and_majority_group():
    contexts = ContextSet(
        ids=np.arange(4),
        feature_names=("g",),
        observed=np.zeros((4, 1), dtype=np.float32),
        params={},
        groups=np.array(["low_g", "low_g", "low_g", "high_g"]),
    )
    root = NodeRecord("0", None, 0, "ppo", n_contexts=4, members=[0, 1, 2, 3])
    child = NodeRecord("0.1", "0", 1, "ppo", NodeStatus.PRUNED, n_contexts=3, members=[1, 2, 3])
    assert node_label(root, contexts) == "root: 4 ctx, 75% low_g"
    assert node_label(child, contexts) == "0.1: 3 ctx, 67% low_g (pruned)"
    assert majority_group(child, ContextSet(**{**vars(contexts), "groups": None})) is None


def test_report_bodies_become_html_tables_lists_and_paragraphs():
    body = "\n".join(
        [
            "| method | value | 95% |",
            "|---|---|---|",
            "| pi_base <b> | -1,407.27 | [-1.5, -1.2] |",
            "",
            "- **critic** share: `0.8`",
            "- clustering share: 0.2",
            "",
            "one line",
            "another",
        ]
    )
    out = markdown_html(body)
    assert "<th>method</th><th>value</th><th>95%</th>" in out
    assert "<td>pi_base &lt;b&gt;</td><td class='num'>-1,407.27</td>" in out
    assert "<td>[-1.5, -1.2]</td>" in out  # an interval is text, not a number
    assert "<ul><li><strong>critic</strong> share: <code>0.8</code></li>" in out
    assert "<p>one line<br>another</p>" in out and "|" not in out


def test_the_page_links_each_section_and_the_data_files():
    class S(NamedTuple):
        title: str
        body: str
        images: list[str]

    html = page("job", "what it is", [S("ppo, train contexts", "x", ["a.png"])], files=["r.csv"])
    assert "<a href='#ppo-train-contexts'>" in html and "<h2 id='ppo-train-contexts'>" in html
    assert "<img src='a.png'" in html and "<a href='r.csv'>" in html
