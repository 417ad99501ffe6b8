# Paper Section V-A for CartPole: 3 effective features (gravity, pole mass, pole length) and
# 3 dummies. True groups: low magnitudes (Earth-like defaults) for ids 0-99, high for 100-199.
# Values chosen so both groups are playable: the heavy, long pole (1.0 = twice the default
# half-length) under 2x gravity falls at a rate similar to the default pole (the fall rate
# scales like sqrt(g / l)), so it is harder to stabilise (more mass to push) but not
# impossible; masspole stays inside CARL's [0.01, 1] and length inside [0.05, 5].
# The dummies split ids 50-149 vs the rest, across the true groups.
name: dummy-cartpole
description: CartPole, gravity/masspole/length effective plus three dummies (paper V-A).
env:
  family: cartpole
  max_episode_steps: 200
contexts:
  n: 200
  seed: 0
  features:
    - name: gravity
      kind: effective
      ranges:
        - {ids: [0, 99], dist: normal, mean: 9.8, std: 0.5}
        - {ids: [100, 199], dist: normal, mean: 20.0, std: 1.5}
    - name: masspole
      kind: effective
      ranges:
        - {ids: [0, 99], dist: normal, mean: 0.1, std: 0.01}
        - {ids: [100, 199], dist: normal, mean: 0.5, std: 0.05}
    - name: length
      kind: effective
      ranges:
        - {ids: [0, 99], dist: normal, mean: 0.5, std: 0.05}
        - {ids: [100, 199], dist: normal, mean: 1.0, std: 0.1}
    - name: dummy_1
      kind: dummy
      ranges:
        - {ids: [0, 49], dist: normal, mean: 10.0, std: 3.0}
        - {ids: [50, 149], dist: normal, mean: 400.0, std: 120.0}
        - {ids: [150, 199], dist: normal, mean: 10.0, std: 3.0}
    - name: dummy_2
      kind: dummy
      ranges:
        - {ids: [0, 49], dist: normal, mean: 5.0, std: 2.0}
        - {ids: [50, 149], dist: normal, mean: 200.0, std: 60.0}
        - {ids: [150, 199], dist: normal, mean: 5.0, std: 2.0}
    - name: dummy_3
      kind: dummy
      ranges:
        - {ids: [0, 49], dist: uniform, low: 0.0, high: 20.0}
        - {ids: [50, 149], dist: uniform, low: 300.0, high: 500.0}
        - {ids: [150, 199], dist: uniform, low: 0.0, high: 20.0}
  groups:
    - {ids: [0, 99], label: low}
    - {ids: [100, 199], label: high}
training:
  algorithm: ppo
  env_steps: 100000
