# Transformation-CartPole at CartPole-v1's 500-step cap, widened so that it does not saturate
# (the paper's 200-step transformation-cartpole.yaml does): the transformation drives the
# pole's half-length, length = c_g2 - c_g1: ~0.15 m (0.3x the default; falls fast) for ids
# 0-99 and ~1.0 m (2x) for 100-199, while c_g1 trends 50 vs 150 across the groups (raw K-means
# follows that). bench/saturation.py measures pi_base (F1) per group against the cap.
name: transformation-cartpole-500
description: CartPole at the 500-step cap, pole half-length = c_g2 - c_g1 (0.3x / 2x the default).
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
        - {ids: [0, 49], dist: normal, mean: 50.15, std: 0.01}
        - {ids: [50, 99], dist: normal, mean: 150.15, std: 0.01}
        - {ids: [100, 149], dist: normal, mean: 151.0, std: 0.05}
        - {ids: [150, 199], dist: normal, mean: 51.0, std: 0.05}
  transformations:
    - {param: length, terms: {c_g2: 1.0, c_g1: -1.0}}
  groups:
    - {ids: [0, 99], label: short_pole}
    - {ids: [100, 199], label: long_pole}
training:
  algorithm: ppo
  env_steps: 100000
