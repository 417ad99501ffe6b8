# A context set with no structure to find: gravity g varies in one narrow, continuous band
# (U[9, 11], no groups) and a dummy feature has two far-apart modes (N(10, 3) / N(400, 120)),
# as in dummy-pendulum. Raw K-means splits by the dummy; a context tower that is not yet
# trained can still carry it (its initial weights read every input), and silhouettes on a
# continuum are often above 0.5. The tree must not split here: with `tree.prune` (the
# default) a split whose children are no better than the root is undone, and the root is
# the only policy. tests/test_prune.py runs it.
name: no-structure-pendulum
description: Pendulum, g in one narrow band plus a two-mode dummy feature (nothing to split).
env:
  family: pendulum
contexts:
  n: 200
  seed: 0
  features:
    - name: g
      kind: effective
      ranges:
        - {ids: [0, 199], dist: uniform, low: 9.0, high: 11.0}
    - name: dummy
      kind: dummy
      ranges:
        - {ids: [0, 99], dist: normal, mean: 10.0, std: 3.0}
        - {ids: [100, 199], dist: normal, mean: 400.0, std: 120.0}
training:
  algorithm: ppo
  env_steps: 100000
tree:
  rule: structure
  max_depth: 1
