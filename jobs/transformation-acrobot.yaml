# Paper Section V-B for Acrobot: the lower link's length LINK_LENGTH_2 = c_g2 - c_g1;
# ~1.0 m for ids 0-99 and ~2.0 m for 100-199, while c_g1 trends 10 vs 30 across the groups.
# 200-step episodes (the paper's -200 floor).
# DEGENERATE, kept as the paper wrote it: gymnasium's Acrobot (and CARL's) reads LINK_LENGTH_2
# only in render(), so both "true groups" are one MDP (the effect check of ctxtree validate
# measures a difference of 0; accept_no_effect runs it deliberately). The corrected variant,
# transformation-acrobot-mass.yaml, drives LINK_MASS_2 instead.
name: transformation-acrobot
description: DEGENERATE (LINK_LENGTH_2 has no effect on the dynamics) - Acrobot, lower link length = c_g2 - c_g1 (paper V-B).
env:
  family: acrobot
  max_episode_steps: 200
contexts:
  n: 200
  seed: 0
  features:
    - name: c_g1
      kind: transformation
      ranges:
        - {ids: [0, 49], dist: normal, mean: 10.0, std: 0.05}
        - {ids: [50, 149], dist: normal, mean: 30.0, std: 0.05}
        - {ids: [150, 199], dist: normal, mean: 10.0, std: 0.05}
    - name: c_g2
      kind: transformation
      ranges:
        - {ids: [0, 49], dist: normal, mean: 11.0, std: 0.05}
        - {ids: [50, 99], dist: normal, mean: 31.0, std: 0.05}
        - {ids: [100, 149], dist: normal, mean: 32.0, std: 0.1}
        - {ids: [150, 199], dist: normal, mean: 12.0, std: 0.1}
  transformations:
    - {param: LINK_LENGTH_2, terms: {c_g2: 1.0, c_g1: -1.0}}
  accept_no_effect: [LINK_LENGTH_2]  # see the header: no effect, run as the paper did
  groups:
    - {ids: [0, 99], label: short_link}
    - {ids: [100, 199], label: long_link}
training:
  algorithm: ppo
  env_steps: 100000
