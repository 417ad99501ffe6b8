# A depth-2 tree whose siblings differ a lot in size (bench/tree_wall.py, tests/test_driver.py):
# 200 toy contexts in four groups of 120/40/30/10, split by raw K-means (K = 2) on c1 at the
# root (160/40) and on c2 below, and the paper's rule with epsilon 1 so every child splits once.
# Under budget: proportional the nodes get 20k, 16k/4k, 12k/4k/3k/1k env steps: the small
# child's children train while its large sibling still does (the tree has no level barrier).
name: unbalanced-toy
description: Depth-2 toy tree with siblings of very different sizes (scheduling, not learning).
env:
  family: toy
contexts:
  n: 200
  seed: 0
  features:
    - name: c1
      kind: effective
      ranges:
        - {ids: [0, 119], dist: normal, mean: -5.0, std: 0.05}
        - {ids: [120, 159], dist: normal, mean: -5.0, std: 0.05}
        - {ids: [160, 189], dist: normal, mean: 5.0, std: 0.05}
        - {ids: [190, 199], dist: normal, mean: 5.0, std: 0.05}
    - name: c2
      kind: effective
      ranges:
        - {ids: [0, 119], dist: normal, mean: 4.0, std: 0.05}
        - {ids: [120, 159], dist: normal, mean: 5.0, std: 0.05}
        - {ids: [160, 189], dist: normal, mean: 4.0, std: 0.05}
        - {ids: [190, 199], dist: normal, mean: 5.0, std: 0.05}
training:
  algorithm: ppo
  env_steps: 20000
clustering:
  metric: raw
  k: 2
tree:
  rule: paper
  epsilon: 1.0
  max_depth: 2
  budget: proportional
  min_node_steps: 1000
  prune: false
  init: scratch   # the paper's children: the benches' tree shape, unjudged
