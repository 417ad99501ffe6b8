"""training.resources: what each trial reserves reaches RLlib and Tune, and a cluster too small
for one trial is refused before anything trains."""

from __future__ import annotations

import pytest
import yaml

from ctxtree.cli import main
from ctxtree.config import ConfigError
from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import parse_job
from ctxtree.provenance import settings_hash
from ctxtree.training.algorithm import build_algorithm_config
from ctxtree.training.resources import require_cluster_fits, trial_resources

from conftest import JOBS

BIG = {"cpus_per_trial": 2, "cpus_per_env_runner": 3, "num_learners": 0, "gpus_per_learner": 0.5}


def toy(env_steps: int = 1000, *, runners: int = 0, **resources):
    data = yaml.safe_load((JOBS / "demo-toy.yaml").read_text())
    data["training"].update(env_steps=env_steps, num_env_runners=runners, resources=resources)
    job = parse_job(data)
    return job, sample_contexts(job.contexts)


def test_the_default_trial_reserves_one_cpu():
    job, contexts = toy()
    assert trial_resources(job, contexts).bundles == [{"CPU": 1}]


@pytest.mark.parametrize("algorithm", ["ppo", "a2c", "appo"])
def test_resources_reach_rllib_and_the_trials_placement_group(algorithm):
    job, contexts = toy(runners=2, **BIG)
    job = job.model_copy(
        update={"training": job.training.model_copy(update={"algorithm": algorithm})}
    )
    config = build_algorithm_config(job=job, contexts=contexts)
    assert config.num_cpus_for_main_process == 2
    assert config.num_env_runners == 2 and config.num_cpus_per_env_runner == 3
    assert config.num_learners == 0 and config.num_gpus_per_learner == 0.5
    request = trial_resources(job, contexts)
    assert request.bundles == [{"CPU": 2, "GPU": 0.5}, {"CPU": 3}, {"CPU": 3}]
    assert request.required_resources == {"CPU": 8, "GPU": 0.5}


def test_remote_learners_get_their_own_bundles():
    job, contexts = toy(num_learners=2, gpus_per_learner=1)
    assert trial_resources(job, contexts).bundles == [{"CPU": 1}, {"GPU": 1}, {"GPU": 1}]


def test_resources_are_not_part_of_the_config_hash():
    """Where a run trains, not what it learns: a run resumes on a bigger machine."""
    small, _ = toy()
    big, _ = toy(**BIG)
    more_runners, _ = toy(runners=1)
    assert settings_hash(small) == settings_hash(big)
    assert settings_hash(small) != settings_hash(more_runners)  # a sampling setting


@pytest.mark.parametrize(
    ("resources", "runners", "field"),
    [
        ({"gpus_per_learner": 1}, 0, "training.resources.gpus_per_learner"),
        ({"cpus_per_trial": 3}, 0, "training.resources.cpus_per_trial"),
        ({"cpus_per_env_runner": 2}, 1, "training.resources.cpus_per_env_runner"),
    ],
)
def test_a_trial_the_cluster_cannot_hold_is_refused_naming_the_field(resources, runners, field):
    job, contexts = toy(runners=runners, **resources)
    with pytest.raises(ConfigError) as err:
        require_cluster_fits(job, contexts, {"CPU": 2.0, "memory": 1e9})
    assert err.value.path == field and "the Ray cluster has" in str(err.value)


def test_a_trial_that_fits_is_returned():
    job, contexts = toy(runners=1)
    assert require_cluster_fits(job, contexts, {"CPU": 2.0}).required_resources == {"CPU": 2}


def test_bad_resources_are_refused_with_the_field_and_value(tmp_path, capsys):
    data = yaml.safe_load((JOBS / "demo-toy.yaml").read_text())
    data["training"]["resources"] = {"gpus_per_learner": -1}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["validate", str(path)]) == 2
    assert "training.resources.gpus_per_learner" in capsys.readouterr().err


def test_validate_prints_what_a_trial_reserves(capsys):
    overrides = ["training.num_env_runners=2", "training.resources.gpus_per_learner=0.5"]
    args = ["validate", str(JOBS / "demo-toy.yaml")] + [a for o in overrides for a in ("--set", o)]
    assert main(args) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("resources"))
    assert "per trial 3 CPU, 0.5 GPU in 3 bundle(s)" in line and "2 remote env runner(s)" in line


def test_a_trial_with_a_remote_env_runner_samples_inside_its_placement_group(ray_local, tmp_path):
    """The trial reserves both CPUs of the local Ray (its process and one env runner): an env
    runner actor started outside the trial's placement group would find no CPU and wait."""
    from ray import tune

    from ctxtree.tree.trial import FixedPlans, plan_trial, trial_trainable

    job, contexts = toy(runners=1)
    plan = plan_trial(job, node_id="base", members=contexts.ids.tolist(), architecture="f1")
    tuner = tune.Tuner(
        trial_trainable(job=job, contexts=contexts, plans=FixedPlans({"base": plan})),
        param_space={"node_id": tune.grid_search(["base"])},
        tune_config=tune.TuneConfig(time_budget_s=240),  # a hang fails, not blocks, the test
        run_config=tune.RunConfig(storage_path=str(tmp_path), name="runner", verbose=0),
    )
    result = tuner.fit()[0]
    assert result.error is None and result.metrics["env_steps"] >= 1000
