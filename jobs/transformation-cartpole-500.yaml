# Transformation-CartPole at CartPole-v1's 500-step cap, built so that it does not saturate
# (the paper's 200-step transformation-cartpole.yaml does: every F1 method reaches 200). The
# transformation drives the cart's mass, masscart = c_g2 - c_g1: ~1 kg (the default) for ids
# 0-99 and ~5 kg for 100-199, with the push fixed at 4 N for every context (the default is
# 10 N), while c_g1 trends 50 vs 150 across the groups (raw K-means follows that). A pole
# half-length of 0.15 vs 1.0 m driven the same way saturated (pi_base, F1, 100k env steps,
# seeds 10-12: 500 on both groups); bench/results/saturation_transformation-cartpole-500.json
# has pi_base per group for this one.
name: transformation-cartpole-500
description: CartPole at the 500-step cap, cart mass = c_g2 - c_g1 (1 / 5 kg), push 4 N.
env:
  family: cartpole
  max_episode_steps: 500
contexts:
  n: 200
  seed: 0
  features:
    - name: c_g1
      kind: transformation
      ranges:
        - {ids: [0, 49], dist: normal, mean: 50.0, std: 0.01}
        - {ids: [50, 149], dist: normal, mean: 150.0, std: 0.01}
        - {ids: [150, 199], dist: normal, mean: 50.0, std: 0.01}
    - name: c_g2
      kind: transformation
      ranges:
        - {ids: [0, 49], dist: normal, mean: 51.0, std: 0.05}
        - {ids: [50, 99], dist: normal, mean: 151.0, std: 0.05}
        - {ids: [100, 149], dist: normal, mean: 155.0, std: 0.2}
        - {ids: [150, 199], dist: normal, mean: 55.0, std: 0.2}
  transformations:
    - {param: masscart, terms: {c_g2: 1.0, c_g1: -1.0}}
  fixed: {force_mag: 4.0}
  groups:
    - {ids: [0, 99], label: light_cart}
    - {ids: [100, 199], label: heavy_cart}
training:
  algorithm: ppo
  env_steps: 100000
