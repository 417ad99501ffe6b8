# The Figure 2 toy as a full comparison (Section V): `make demo` runs it and writes the report.
# Reward psi_a(s) * (0.01*c1 + c2) + noise: c1 is far apart (-5 / 5) but barely matters,
# c2 is close (4 / 5) and matters. True groups follow c2.
name: toy-comparison
description: Figure 2 toy cMDP; raw K-means splits by c1, value embeddings by c2.
env:
  family: toy
contexts:
  n: 40
  seed: 0
  features:
    - name: c1
      kind: effective
      ranges:
        - {ids: [0, 19], dist: normal, mean: -5.0, std: 0.3}
        - {ids: [20, 39], dist: normal, mean: 5.0, std: 0.3}
    - name: c2
      kind: effective
      ranges:
        - {ids: [0, 9], dist: normal, mean: 4.0, std: 0.05}
        - {ids: [10, 19], dist: normal, mean: 5.0, std: 0.05}
        - {ids: [20, 29], dist: normal, mean: 4.0, std: 0.05}
        - {ids: [30, 39], dist: normal, mean: 5.0, std: 0.05}
  groups:
    - {ids: [0, 9], label: c2_low}
    - {ids: [10, 19], label: c2_high}
    - {ids: [20, 29], label: c2_low}
    - {ids: [30, 39], label: c2_high}
training:
  algorithm: ppo
  env_steps: 8000
# prune off: the toy's best action does not depend on the context, so the split would be
# undone (see jobs/demo-toy.yaml); this job shows Figure 2's clustering and the comparison,
# with the paper's children (from scratch, as the baselines' cluster policies start).
tree:
  max_depth: 1
  prune: false
  init: scratch
experiment:
  seeds: [0]
  generalisation: true  # interpolation and extrapolation sets too (CARL's protocol)
  episodes: 200
  n_mc: 100
