"""Contextual envs: dummy features change nothing, effective ones do, and the APIs hold."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from ctxtree.envs import CONTEXT, OBS, env_config, make_env
from ctxtree.envs.asset_allocation import AssetAllocationContextEnv
from ctxtree.envs.contexts import sample_contexts
from ctxtree.families import FAMILIES, family_spec
from ctxtree.job import load_job, parse_job

from conftest import JOBS, feature, job_dict

EFFECTIVE = {
    "pendulum": ("g", 10.0, 30.0),
    "cartpole": ("masspole", 0.1, 0.9),
    "acrobot": ("LINK_LENGTH_1", 1.0, 2.0),
    "asset_allocation": ("buy_1", 0.01, 0.5),
    "toy": ("c2", 4.0, 5.0),
    "mountain_car_continuous": ("power", 0.0015, 0.003),
}


def test_every_family_is_checked_here():
    assert set(EFFECTIVE) == set(FAMILIES)


def test_a_vector_env_does_not_import_carl():
    """Training's numpy vector envs start without CARL's 0.7 s import (CARL is lazy)."""
    code = (
        "import sys; import ctxtree.envs.pendulum, ctxtree.envs.cartpole, ctxtree.envs.acrobot;"
        "import ctxtree.job; assert 'carl' not in sys.modules, 'carl imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def _env(family: str, rows: list[dict[str, float]], dummy: list[float] | None = None):
    """An env with one context per row (effective values) and an optional dummy feature."""
    n = len(rows)
    feats = []
    for name in rows[0]:
        ranges = [{"ids": [i, i], "dist": "constant", "value": r[name]} for i, r in enumerate(rows)]
        feats.append({"name": name, "kind": "effective", "ranges": ranges})
    if dummy is not None:
        ranges = [{"ids": [i, i], "dist": "constant", "value": v} for i, v in enumerate(dummy)]
        feats.append({"name": "noise", "kind": "dummy", "ranges": ranges})
    job = parse_job(job_dict(family, n=n, features=feats))
    return make_env(env_config(family=family, contexts=sample_contexts(job.contexts)))


def _rollout(env, context_id: int, seed: int = 3, steps: int = 60):
    """Observed states and rewards of a fixed action sequence in one pinned context."""
    obs, _ = env.reset(seed=seed, options={"context_id": context_id})
    rng = np.random.default_rng(0)
    env.action_space.seed(0)
    states, rewards = [obs[OBS]], []
    for _ in range(steps):
        a = (
            env.action_space.sample()
            if not isinstance(env.action_space, gym.spaces.Discrete)
            else int(rng.integers(env.action_space.n))
        )
        obs, r, term, trunc, _ = env.step(a)
        states.append(obs[OBS])
        rewards.append(r)
        if term or trunc:
            break
    return np.array(states), np.array(rewards)


@pytest.mark.parametrize("family", list(EFFECTIVE))
def test_dummy_changes_nothing_effective_changes_something(family):
    name, lo, hi = EFFECTIVE[family]
    env = _env(family, [{name: lo}, {name: lo}, {name: hi}], dummy=[-7.0, 900.0, -7.0])
    s0, r0 = _rollout(env, 0)
    s1, r1 = _rollout(env, 1)
    s2, r2 = _rollout(env, 2)
    np.testing.assert_array_equal(s0, s1)
    np.testing.assert_array_equal(r0, r1)
    assert s0.shape != s2.shape or not np.allclose(s0, s2) or not np.allclose(r0, r2)


@pytest.mark.parametrize("family", list(EFFECTIVE))
def test_env_checker_and_observation_layout(family):
    name, lo, hi = EFFECTIVE[family]
    env = _env(family, [{name: lo}, {name: hi}], dummy=[1.0, 2.0])
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert set(obs) == {OBS, CONTEXT}
    assert obs[CONTEXT].dtype == np.float32 and obs[CONTEXT].shape == (2,)
    assert info["context_id"] in (0, 1)
    row = [lo, hi][info["context_id"]]
    np.testing.assert_allclose(obs[CONTEXT], [row, [1.0, 2.0][info["context_id"]]], rtol=1e-6)


def test_simulator_receives_the_parameters():
    job = load_job(JOBS / "dummy-cartpole.yaml")
    cs = sample_contexts(job.contexts)
    env = make_env(env_config(family="cartpole", contexts=cs, max_episode_steps=200))
    env.reset(seed=0, options={"context_id": 150})
    sim = env.simulator
    p = cs.params_of(150)
    assert sim.gravity == pytest.approx(p["gravity"]) and sim.length == pytest.approx(p["length"])
    # gymnasium's CartPole caches these in __init__; ctxtree keeps them consistent.
    assert sim.total_mass == pytest.approx(p["masspole"] + sim.masscart)
    assert sim.polemass_length == pytest.approx(p["masspole"] * p["length"])
    assert not hasattr(sim, "dummy_1")


def test_transformation_reaches_the_simulator():
    job = load_job(JOBS / "transformation-pendulum.yaml")
    cs = sample_contexts(job.contexts)
    env = make_env(env_config(family="pendulum", contexts=cs))
    for cid in (0, 120):
        obs, _ = env.reset(seed=1, options={"context_id": cid})
        c_g1, c_g2 = obs[CONTEXT]
        assert env.simulator.g == pytest.approx(float(c_g2) - float(c_g1), abs=1e-3)


def test_contexts_are_drawn_per_env_copy_not_in_lockstep():
    cs = sample_contexts(load_job(JOBS / "dummy-pendulum.yaml").contexts)
    cfg = env_config(family="pendulum", contexts=cs)

    def sequence(seed: int) -> list[int]:
        env = make_env(cfg)
        ids = [env.reset(seed=seed)[1]["context_id"]]
        ids += [env.reset()[1]["context_id"] for _ in range(19)]
        return ids

    assert sequence(1) == sequence(1)
    assert sequence(1) != sequence(2)
    assert len(set(sequence(1))) > 10


def test_asset_allocation_accounting():
    job = parse_job(
        job_dict(
            "asset_allocation",
            n=1,
            features=[
                feature("initial_cash", n=1, dist="constant", value=500.0),
                feature("buy_1", n=1, dist="constant", value=0.05),
                feature("sell_1", n=1, dist="constant", value=0.2),
            ],
        )
    )
    env = AssetAllocationContextEnv(contexts=sample_contexts(job.contexts))
    obs, _ = env.reset(seed=0)
    cash, price = obs[OBS][0], obs[OBS][1]
    assert cash == 500.0
    obs, *_ = env.step(np.array([10.0, 0.0, 0.0], dtype=np.float32))
    assert obs[OBS][0] == pytest.approx(500.0 - 10 * price * 1.05, rel=1e-5)
    assert obs[OBS][4] == 10.0
    cash_before, price_now = obs[OBS][0], obs[OBS][1]
    obs, *_ = env.step(np.array([-4.0, 0.0, 0.0], dtype=np.float32))
    assert obs[OBS][0] == pytest.approx(cash_before + 4 * price_now * 0.8, rel=1e-5)
    assert obs[OBS][4] == 6.0


def test_asset_allocation_survives_out_of_range_actions_and_pays_final_wealth():
    cs = sample_contexts(load_job(JOBS / "contextual-asset-allocation.yaml").contexts)
    env = make_env(env_config(family="asset_allocation", contexts=cs))
    env.reset(seed=0)
    total, steps, done = 0.0, 0, False
    while not done:
        obs, r, term, trunc, _ = env.step(np.array([1e9, -1e9, np.nan], dtype=np.float32))
        total, steps, done = total + r, steps + 1, term or trunc
    assert steps == 10
    assert total == pytest.approx(float(obs[OBS][0] + obs[OBS][1:4] @ obs[OBS][4:7]), rel=1e-4)


def test_asset_allocation_price_trends():
    cs = sample_contexts(load_job(JOBS / "contextual-asset-allocation.yaml").contexts)
    env = make_env(env_config(family="asset_allocation", contexts=cs))
    prices = []
    for seed in range(30):
        obs, _ = env.reset(seed=seed)
        path = [obs[OBS][1:4]]
        for _ in range(9):
            obs, *_ = env.step(np.zeros(3, dtype=np.float32))
            path.append(obs[OBS][1:4])
        prices.append(path)
    mean = np.mean(prices, axis=0)  # periods x stocks
    slope = np.polyfit(np.arange(10), mean, 1)[0]
    assert slope[0] > 0.5 and abs(slope[1]) < 0.2 and slope[2] < -0.5


CARL_FAMILIES = [name for name, spec in FAMILIES.items() if spec.carl is not None]


@pytest.mark.parametrize("family", CARL_FAMILIES)
def test_parameter_table_matches_carls_declarations(family):
    from ctxtree.envs.carl_family import carl_class

    spec = family_spec(family)
    assert spec.carl is not None
    carl = carl_class(spec.carl.carl_class).get_context_features()
    for name, param in spec.parameters.items():
        declared = carl[name]
        assert param.default == pytest.approx(declared.default_value), name
        assert param.low == declared.lower and param.high == declared.upper, name
