# Paper Section V-A for Acrobot: the paper lists FOUR effective features here (both link
# lengths and both link masses) plus three dummies; this job follows the paper. True groups:
# default-sized links (1 m, 1 kg) for ids 0-99, larger and heavier links for 100-199 (1.5 m,
# 2 kg: still swingable with Acrobot's fixed torque of 1, but slower to swing up). The goal
# is a height of the tip in units of the default links (gymnasium's _terminal reads the
# angles only), so it does not move with the link lengths. LINK_LENGTH_2 is read only by
# gymnasium's render(): the effect check (ctxtree validate) measures no effect, and it is
# accepted deliberately below, as the paper listed it; the groups still differ through the
# other three. Bounds: CARL's [0.1, 10] for both.
# 200-step episodes, so -200 is the floor (the paper's Table I/II scale).
name: dummy-acrobot
description: Acrobot, link lengths and masses effective plus three dummies (paper V-A).
env:
  family: acrobot
  max_episode_steps: 200
contexts:
  n: 200
  seed: 0
  features:
    - name: LINK_LENGTH_1
      kind: effective
      ranges:
        - {ids: [0, 99], dist: normal, mean: 1.0, std: 0.05}
        - {ids: [100, 199], dist: normal, mean: 1.5, std: 0.1}
    - name: LINK_LENGTH_2
      kind: effective
      ranges:
        - {ids: [0, 99], dist: normal, mean: 1.0, std: 0.05}
        - {ids: [100, 199], dist: normal, mean: 1.5, std: 0.1}
    - name: LINK_MASS_1
      kind: effective
      ranges:
        - {ids: [0, 99], dist: normal, mean: 1.0, std: 0.05}
        - {ids: [100, 199], dist: normal, mean: 2.0, std: 0.1}
    - name: LINK_MASS_2
      kind: effective
      ranges:
        - {ids: [0, 99], dist: normal, mean: 1.0, std: 0.05}
        - {ids: [100, 199], dist: normal, mean: 2.0, std: 0.1}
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
  accept_no_effect: [LINK_LENGTH_2]  # the paper's feature, read only by render()
  groups:
    - {ids: [0, 99], label: low}
    - {ids: [100, 199], label: high}
training:
  algorithm: ppo
  env_steps: 100000
