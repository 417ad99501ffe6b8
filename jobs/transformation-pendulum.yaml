# Paper Section V-B for Pendulum: the context is (c_g1, c_g2) and the true gravity is
# g = c_g2 - c_g1. Each observed variable has a dominant trend of its own (c_g1 around 100 or
# 300, which raw K-means follows), while the difference forms the true groups: g ~ 10 for ids
# 0-99 and g ~ 50 for ids 100-199, in both halves of the c_g1 trend.
name: transformation-pendulum
description: Pendulum, gravity = c_g2 - c_g1 (paper V-B).
env:
  family: pendulum
contexts:
  n: 200
  seed: 0
  features:
    - name: c_g1
      kind: transformation
      ranges:
        - {ids: [0, 49], dist: normal, mean: 100.0, std: 1.0}
        - {ids: [50, 149], dist: normal, mean: 300.0, std: 1.0}
        - {ids: [150, 199], dist: normal, mean: 100.0, std: 1.0}
    - name: c_g2
      kind: transformation
      ranges:
        - {ids: [0, 49], dist: normal, mean: 110.0, std: 0.5}
        - {ids: [50, 99], dist: normal, mean: 310.0, std: 0.5}
        - {ids: [100, 149], dist: normal, mean: 350.0, std: 4.0}
        - {ids: [150, 199], dist: normal, mean: 150.0, std: 4.0}
  transformations:
    - {param: g, terms: {c_g2: 1.0, c_g1: -1.0}}
  groups:
    - {ids: [0, 99], label: low_g}
    - {ids: [100, 199], label: high_g}
training:
  algorithm: ppo
  env_steps: 100000
