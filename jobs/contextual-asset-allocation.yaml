# Paper Section V-C: OR-Gym asset allocation, 200 contexts in four fee scenarios of 50.
# Context [initial_cash, buy_1, sell_1, buy_2, sell_2, buy_3, sell_3]; fees are proportional
# (OR-Gym's model). Low fee ~1%; high fee 50% for stock 1 and 10% for stocks 2 and 3:
#   ids   0- 49  low for all stocks
#   ids  50- 99  low for stock 1, high for stocks 2 and 3
#   ids 100-149  high for stock 1, low for stocks 2 and 3
#   ids 150-199  high for all stocks
# Initial cash is the same for all (1000): the paper's raw K-means split follows stock 1's
# fee, which only holds when cash does not vary on a larger scale than the fees.
name: contextual-asset-allocation
description: OR-Gym asset allocation with four transaction-fee scenarios (paper V-C).
env:
  family: asset_allocation
contexts:
  n: 200
  seed: 0
  features:
    - name: initial_cash
      kind: effective
      ranges:
        - {ids: [0, 199], dist: constant, value: 1000.0}
    - name: buy_1
      kind: effective
      ranges:
        - {ids: [0, 49], dist: normal, mean: 0.01, std: 0.001}
        - {ids: [50, 99], dist: normal, mean: 0.01, std: 0.001}
        - {ids: [100, 149], dist: normal, mean: 0.5, std: 0.02}
        - {ids: [150, 199], dist: normal, mean: 0.5, std: 0.02}
    - name: sell_1
      kind: effective
      ranges:
        - {ids: [0, 49], dist: normal, mean: 0.01, std: 0.001}
        - {ids: [50, 99], dist: normal, mean: 0.01, std: 0.001}
        - {ids: [100, 149], dist: normal, mean: 0.5, std: 0.02}
        - {ids: [150, 199], dist: normal, mean: 0.5, std: 0.02}
    - name: buy_2
      kind: effective
      ranges:
        - {ids: [0, 49], dist: normal, mean: 0.01, std: 0.001}
        - {ids: [50, 99], dist: normal, mean: 0.1, std: 0.005}
        - {ids: [100, 149], dist: normal, mean: 0.01, std: 0.001}
        - {ids: [150, 199], dist: normal, mean: 0.1, std: 0.005}
    - name: sell_2
      kind: effective
      ranges:
        - {ids: [0, 49], dist: normal, mean: 0.01, std: 0.001}
        - {ids: [50, 99], dist: normal, mean: 0.1, std: 0.005}
        - {ids: [100, 149], dist: normal, mean: 0.01, std: 0.001}
        - {ids: [150, 199], dist: normal, mean: 0.1, std: 0.005}
    - name: buy_3
      kind: effective
      ranges:
        - {ids: [0, 49], dist: normal, mean: 0.01, std: 0.001}
        - {ids: [50, 99], dist: normal, mean: 0.1, std: 0.005}
        - {ids: [100, 149], dist: normal, mean: 0.01, std: 0.001}
        - {ids: [150, 199], dist: normal, mean: 0.1, std: 0.005}
    - name: sell_3
      kind: effective
      ranges:
        - {ids: [0, 49], dist: normal, mean: 0.01, std: 0.001}
        - {ids: [50, 99], dist: normal, mean: 0.1, std: 0.005}
        - {ids: [100, 149], dist: normal, mean: 0.01, std: 0.001}
        - {ids: [150, 199], dist: normal, mean: 0.1, std: 0.005}
  groups:
    - {ids: [0, 49], label: low_all}
    - {ids: [50, 99], label: low1_high23}
    - {ids: [100, 149], label: high1_low23}
    - {ids: [150, 199], label: high_all}
training:
  algorithm: ppo
  env_steps: 100000
