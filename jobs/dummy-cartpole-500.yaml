# Dummy-CartPole at CartPole-v1's 500-step cap, with wide ranges so that it does not saturate
# (the paper's 200-step dummy-cartpole.yaml saturates: every F1 method reaches 200). Pole
# lengths and masses span about 0.2x-2x CARL's defaults as SD-MBTL does: a short, light pole
# (half-length 0.1-0.2 m, 0.02-0.05 kg) falls about twice as fast as the default one (the fall
# rate scales like sqrt(g / l)) and needs quick, small pushes; a long, heavy pole (0.8-1.2 m,
# 0.15-0.25 kg) under 1.5x gravity falls slowly, on a 4-6 kg cart pushed with 4-6 N (the
# defaults are 1 kg and 10 N). Pole lengths and masses alone saturated: pi_base (F1, 100k env
# steps, seeds 10-12) held 500 on both groups; with the heavy, weakly pushed cart it holds
# 247 [144, 350] on long_heavy and 500 on short_light (bench/results/
# saturation_dummy-cartpole-500.json). Five effective features; the paper's 200-step
# setting has three.
# The dummies split ids 50-149 vs the rest, across the true groups.
name: dummy-cartpole-500
description: CartPole at the 500-step cap, wide pole lengths and masses (0.2x-2x) plus three dummies.
env:
  family: cartpole
  max_episode_steps: 500
contexts:
  n: 200
  seed: 0
  features:
    - name: masscart
      kind: effective
      ranges:
        - {ids: [0, 99], dist: constant, value: 1.0}
        - {ids: [100, 199], dist: uniform, low: 4.0, high: 6.0}
    - name: force_mag
      kind: effective
      ranges:
        - {ids: [0, 99], dist: constant, value: 10.0}
        - {ids: [100, 199], dist: uniform, low: 4.0, high: 6.0}
    - name: gravity
      kind: effective
      ranges:
        - {ids: [0, 99], dist: normal, mean: 9.8, std: 0.5}
        - {ids: [100, 199], dist: normal, mean: 14.7, std: 1.0}
    - name: masspole
      kind: effective
      ranges:
        - {ids: [0, 99], dist: uniform, low: 0.02, high: 0.05}
        - {ids: [100, 199], dist: uniform, low: 0.15, high: 0.25}
    - name: length
      kind: effective
      ranges:
        - {ids: [0, 99], dist: uniform, low: 0.1, high: 0.2}
        - {ids: [100, 199], dist: uniform, low: 0.8, high: 1.2}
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
    - {ids: [0, 99], label: short_light}
    - {ids: [100, 199], label: long_heavy}
training:
  algorithm: ppo
  env_steps: 100000
