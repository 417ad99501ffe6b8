# The paper's Figure 2 example, small: the embedded default of `make demo` (minutes on 2 CPUs).
# Reward psi_a(s) * (0.01*c1 + c2) + noise: c1 is far apart (-5 / 5) but barely matters,
# c2 is close (4 / 5) and matters. True groups follow c2.
name: demo-toy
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
# The toy's best action (the larger x_a) does not depend on the context, so no split can
# pay: with tree.prune on (the default) the root's split would be undone, the root being as
# good on each cluster as its children (tests/test_prune.py). Off here, to show Figure 2's
# clustering.
tree:
  prune: false
  init: scratch   # Algorithm 1 as the paper runs it: children from scratch, no judgement
