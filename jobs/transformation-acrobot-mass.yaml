# Paper Section V-B for Acrobot, corrected: the paper's transformation drives LINK_LENGTH_2,
# which gymnasium's Acrobot never reads outside render() (transformation-acrobot.yaml, kept
# as written, is degenerate). Here the same contexts drive the lower link's MASS,
# LINK_MASS_2 = c_g2 - c_g1: ~1.0 kg for ids 0-99 and ~2.0 kg for 100-199, while c_g1 trends
# 10 vs 30 across the groups (the effect check of ctxtree validate measures that it changes
# the transitions; tests/test_effects.py checks that the two groups' dynamics differ).
# 200-step episodes (the paper's -200 floor).
name: transformation-acrobot-mass
description: Acrobot, lower link mass = c_g2 - c_g1 (paper V-B corrected to a parameter with an effect).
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
    - {param: LINK_MASS_2, terms: {c_g2: 1.0, c_g1: -1.0}}
  groups:
    - {ids: [0, 99], label: light_link}
    - {ids: [100, 199], label: heavy_link}
training:
  algorithm: ppo
  env_steps: 100000
