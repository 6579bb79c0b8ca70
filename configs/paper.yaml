# Every number the paper gives (Chen & Li, "Macro and Micro RL for Playing Nine-ball Pool",
# §III-B, §III-C "Training details", §IV). Where the paper is silent the library default holds.
name: paper
net:
  channels: [64, 64, 128, 128, 256, 256]   # two 7x7/3, two 5x5, two 3x3
  kernels: [7, 7, 5, 5, 3, 3]
  strides: [3, 3, 1, 1, 1, 1]
  dense: 512
  height: 125                               # planes resized to 62 x 125
  width: 62
  policy_residual: false
learner:
  lr: 1.0e-4
  betas: [0.9, 0.999]
  eps: 1.0e-8
  batch: 32
  gamma: 0.95
  target_update: 0                          # the paper bootstraps from the current net
search:
  alpha: 0.95
  gamma: 0.95
  max_steps: 200                            # MAXSTEPS of Algorithm 1
  t_multiplier: 2.0
  batch_size: 1                             # trials one at a time, as the paper
  mean_first: false                         # every trial is pi + delta (Algorithm 1)
selfplay:
  noise: fastfiz                            # beyond the paper (noise-free there): see docs/learning.md
  games_per_iteration: 64
  max_macros: 8
  sweep: false                              # Omega(s) from geometry only
  explore: 1                                # the paper's trial spread (players: 2 under noise)
train:
  iterations: 100000
  replay_capacity: 200000                   # the latest 200,000 tuples
  updates_per_iteration: 64
  warmup_tuples: 1000
  eval_games: 200
