# Paper Section V-A, exactly: N=200; gravity g ~ N(10, 1) for ids 0-99 and N(50, 5) for
# 100-199 (the true groups); one dummy feature ~ N(400, 120) for ids 50-149 and N(10, 3)
# otherwise, so raw K-means splits by the dummy, not by gravity.
name: dummy-pendulum
description: Pendulum, effective gravity g plus one dummy feature (paper V-A).
env:
  family: pendulum
contexts:
  n: 200
  seed: 0
  features:
    - name: g
      kind: effective
      ranges:
        - {ids: [0, 99], dist: normal, mean: 10.0, std: 1.0}
        - {ids: [100, 199], dist: normal, mean: 50.0, std: 5.0}
    - name: dummy
      kind: dummy
      ranges:
        - {ids: [0, 49], dist: normal, mean: 10.0, std: 3.0}
        - {ids: [50, 149], dist: normal, mean: 400.0, std: 120.0}
        - {ids: [150, 199], dist: normal, mean: 10.0, std: 3.0}
  groups:
    - {ids: [0, 99], label: low_g}
    - {ids: [100, 199], label: high_g}
training:
  algorithm: ppo
  env_steps: 100000
