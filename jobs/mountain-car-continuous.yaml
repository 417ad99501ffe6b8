# The worked example of adding an env family (docs/contributing.md, "Adding an env family"):
# continuous Mountain Car from CARL, added as one file (service/ctxtree/families/
# mountain_car_continuous.py) and one registry line. Two engine powers, one dummy feature;
# no tuned defaults and no benchmark behind it.
name: mountain-car-continuous
description: CARL continuous Mountain Car, a weak and a strong engine (power), one dummy.
env:
  family: mountain_car_continuous
  max_episode_steps: 200
contexts:
  n: 40
  seed: 0
  features:
    - name: power
      kind: effective
      ranges:
        - {ids: [0, 19], dist: uniform, low: 0.0010, high: 0.0015}
        - {ids: [20, 39], dist: uniform, low: 0.0030, high: 0.0040}
    - name: d
      kind: dummy
      ranges: [{ids: [0, 39], dist: normal, mean: 0.0, std: 1.0}]
  groups:
    - {ids: [0, 19], label: weak_engine}
    - {ids: [20, 39], label: strong_engine}
training:
  algorithm: ppo
  env_steps: 20000
