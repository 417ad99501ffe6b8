"""F0/F1 RLModules: the factorised critic, embeddings, inference-only copies, checkpoints."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.rl_module import RLModule

from ctxtree.envs import CONTEXT, OBS, env_config, make_env
from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import load_job
from ctxtree.training.algorithm import module_spec

from conftest import JOBS


def _setup(job_name: str, architecture: str, *, inference_only: bool = False, **model):
    job = load_job(JOBS / f"{job_name}.yaml")
    cs = sample_contexts(job.contexts)
    env = make_env(env_config(family=job.env.family, contexts=cs))
    training = job.training.model_copy(
        update={"model": job.training.model.model_copy(update=model)}
    )
    spec = module_spec(
        architecture=architecture, contexts=cs, training=training, family=job.env.family
    )
    spec.observation_space, spec.action_space = env.observation_space, env.action_space
    spec.inference_only = inference_only
    return spec.build(), env, cs


def _batch(env, n: int = 64, seed: int = 0) -> dict:
    env.reset(seed=seed)
    states, contexts = [], []
    for i in range(n):
        obs, _ = env.reset(seed=seed + i)
        states.append(obs[OBS])
        contexts.append(obs[CONTEXT])
    return {
        Columns.OBS: {
            OBS: torch.as_tensor(np.array(states)),
            CONTEXT: torch.as_tensor(np.array(contexts)),
        }
    }


def test_f1_value_is_the_inner_product_of_the_towers():
    module, env, _ = _setup("dummy-pendulum", "f1")
    batch = _batch(env)
    with torch.no_grad():
        values = module.compute_values(batch)
        state, context = module._inputs(batch)
        manual = (module.phi_s(state) * module.phi_c(context)).sum(-1)
    assert values.shape == (64,)
    torch.testing.assert_close(values, manual)
    q = module.model_config["embedding_dim"]
    assert module.phi_c(context).shape == (64, q)


def test_two_towers_are_independent_mlps():
    # dummy-pendulum: state 3, context 2, so the context tower's first layer has a padded row
    module, env, _ = _setup("dummy-pendulum", "f1")
    state, context = module._inputs(_batch(env, n=16))
    first = module.towers.weights[0]
    assert first.shape[1] > module.ctx_dim, "this test needs a padded input row"
    state = state.clone().requires_grad_(True)
    context = context.clone().requires_grad_(True)
    phi_s, phi_c = module.towers.both(state, context)
    torch.testing.assert_close(phi_s, module.phi_s(state.detach()))
    torch.testing.assert_close(phi_c, module.phi_c(context.detach()))
    phi_s.sum().backward(retain_graph=True)
    assert float(context.grad.abs().sum()) == 0.0  # phi_s never sees the context
    assert float(first.grad[1].abs().sum()) == 0.0  # nor the context tower's weights
    state.grad = None
    phi_c.sum().backward(retain_graph=True)
    assert float(state.grad.abs().sum()) == 0.0  # phi_c never sees the state
    first.grad = None
    (phi_s * phi_c).sum().backward()  # the critic's value, as training computes it
    padded = first.grad[1, module.ctx_dim :]
    assert padded.numel() > 0 and float(padded.abs().sum()) == 0.0  # padded inputs: no gradient
    assert float(first.grad[1, : module.ctx_dim].abs().sum()) > 0.0


def test_context_standardisation_uses_the_node_statistics():
    module, _, cs = _setup("dummy-pendulum", "f1")
    mean, std = cs.observed.mean(0), cs.observed.std(0)
    np.testing.assert_allclose(module.context_norm.mean.numpy(), mean, rtol=1e-4)
    np.testing.assert_allclose(module.context_norm.std.numpy(), std, rtol=1e-4)


def test_constant_context_features_do_not_divide_by_zero():
    module, _, cs = _setup("contextual-asset-allocation", "f1")  # initial_cash is constant
    emb = module.context_embeddings(cs.observed)
    assert np.isfinite(emb).all()


def test_embeddings_are_deterministic_and_raw_differs_from_value_metric_after_training():
    module, env, cs = _setup("dummy-pendulum", "f1")
    a, b = module.context_embeddings(cs.observed), module.context_embeddings(cs.observed)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, module.context_embeddings(cs.observed, metric="raw"))
    module.train()
    module.compute_values(_batch(env))  # a training-mode call records state moments
    assert not np.allclose(
        module.context_embeddings(cs.observed), module.context_embeddings(cs.observed, metric="raw")
    )
    with pytest.raises(ValueError, match="metric"):
        module.context_embeddings(cs.observed, metric="cosine")


def test_value_metric_distances_are_mean_squared_value_differences():
    module, env, cs = _setup("dummy-pendulum", "f1")
    batch = _batch(env, n=128)
    with torch.no_grad():
        state, _ = module._inputs(batch)
        phi_s = module.phi_s(state)
        module.state_moment.zero_()
        module.state_moment_weight.zero_()
        module._track_state_moment(phi_s)
        emb = module.context_embeddings(cs.observed[:5])
        phi_c = torch.as_tensor(module.context_embeddings(cs.observed[:5], metric="raw"))
        values = phi_s @ phi_c.T  # V(s_k, c_i): 128 x 5
    for i, j in [(0, 1), (2, 4), (1, 3)]:
        expected = torch.mean((values[:, i] - values[:, j]) ** 2).item()
        assert np.sum((emb[i] - emb[j]) ** 2) == pytest.approx(expected, rel=1e-3)


def test_inference_only_module_carries_no_critic():
    full, _, _ = _setup("dummy-cartpole", "f1")
    lean, _, cs = _setup("dummy-cartpole", "f1", inference_only=True)
    assert set(full.get_non_inference_attributes()) >= {"towers", "_target_actor"}
    assert not hasattr(lean, "towers")
    assert sum(p.numel() for p in lean.parameters()) < sum(p.numel() for p in full.parameters())
    with pytest.raises(RuntimeError, match="inference-only"):
        lean.context_embeddings(cs.observed)


def test_actor_output_width_matches_the_action_distribution():
    discrete, env_d, _ = _setup("dummy-cartpole", "f0")
    box, env_b, _ = _setup("contextual-asset-allocation", "f0")
    out_d = discrete.forward_inference(_batch(env_d, n=4))[Columns.ACTION_DIST_INPUTS]
    out_b = box.forward_inference(_batch(env_b, n=4))[Columns.ACTION_DIST_INPUTS]
    assert out_d.shape == (4, 2) and out_b.shape == (4, 6)


def test_a_free_log_std_is_one_learned_parameter_per_action_dimension():
    free, env, _ = _setup("dummy-pendulum", "f1", action_std="free")
    batch = _batch(env, n=16)
    out = free.forward_train(batch)[Columns.ACTION_DIST_INPUTS]
    assert out.shape == (16, 2)
    torch.testing.assert_close(out[:, 1], free.actor.log_std.expand(16))  # same for every state
    dist = free.get_train_action_dist_cls().from_logits(out)
    (-dist.logp(torch.zeros(16, 1)).mean()).backward()
    assert free.actor.log_std.grad is not None and free.actor.log_std.grad.abs().item() > 0
    state, _, _ = _setup("dummy-pendulum", "f1", action_std="state")
    assert not hasattr(state.actor, "log_std")
    out = state.forward_train(batch)[Columns.ACTION_DIST_INPUTS]
    assert out.shape == (16, 2) and out[:, 1].std() > 0  # an output of the MLP
    discrete, _, _ = _setup("dummy-cartpole", "f1", action_std="free")
    assert not hasattr(discrete.actor, "log_std")  # Discrete actions have no std


def test_mode_switches_reach_every_submodule():
    module, env, _ = _setup("dummy-pendulum", "f1")
    for mode in (False, False, True, True, False):
        module.train(mode)
        assert all(m.training is mode for m in module.modules())
    module.forward_exploration(_batch(env, n=2))  # RLlib: eval, forward, restore the mode
    assert not any(m.training for m in module.modules())


def test_f0_critic_reads_state_and_context():
    module, env, _ = _setup("dummy-pendulum", "f0")
    batch = _batch(env, n=8)
    values = module.compute_values(batch)
    batch[Columns.OBS][CONTEXT] = batch[Columns.OBS][CONTEXT] + 100.0
    assert values.shape == (8,) and not torch.allclose(values, module.compute_values(batch))
    assert module.get_non_inference_attributes()[0] == "critic"


def test_checkpoint_round_trip_reproduces_embeddings_and_values(tmp_path):
    module, env, cs = _setup("transformation-pendulum", "f1")
    module.train()
    module.compute_values(_batch(env))
    module.eval()
    module.save_to_path(tmp_path / "m")
    restored = RLModule.from_checkpoint(tmp_path / "m")
    np.testing.assert_array_equal(
        restored.context_embeddings(cs.observed), module.context_embeddings(cs.observed)
    )
    batch = _batch(env, n=16)
    with torch.no_grad():
        torch.testing.assert_close(restored.compute_values(batch), module.compute_values(batch))
