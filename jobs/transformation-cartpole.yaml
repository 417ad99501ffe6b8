# Paper Section V-B for CartPole: gravity = c_g2 - c_g1; g ~ 9.8 for ids 0-99 and ~ 25 for
# 100-199, while c_g1 itself trends 50 vs 150 across the groups (raw K-means follows that).
name: transformation-cartpole
description: CartPole, gravity = c_g2 - c_g1 (paper V-B).
env:
  family: cartpole
  max_episode_steps: 200
contexts:
  n: 200
  seed: 0
  features:
    - name: c_g1
      kind: transformation
      ranges:
        - {ids: [0, 49], dist: normal, mean: 50.0, std: 0.5}
        - {ids: [50, 149], dist: normal, mean: 150.0, std: 0.5}
        - {ids: [150, 199], dist: normal, mean: 50.0, std: 0.5}
    - name: c_g2
      kind: transformation
      ranges:
        - {ids: [0, 49], dist: normal, mean: 59.8, std: 0.3}
        - {ids: [50, 99], dist: normal, mean: 159.8, std: 0.3}
        - {ids: [100, 149], dist: normal, mean: 175.0, std: 1.5}
        - {ids: [150, 199], dist: normal, mean: 75.0, std: 1.5}
  transformations:
    - {param: gravity, terms: {c_g2: 1.0, c_g1: -1.0}}
  groups:
    - {ids: [0, 99], label: low_g}
    - {ids: [100, 199], label: high_g}
training:
  algorithm: ppo
  env_steps: 100000
