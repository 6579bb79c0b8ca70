# A second stage after the reference run (docs/learning.md): the shipped weights
# (train.init_from: shipped) trained on, under fastfiz noise, with the search they are
# evaluated with -- the mcts player's budget (K = 64 trials a batch, MAXSTEPS 200, no trial
# cap, 8 macros) instead of cpu.yaml's smaller one -- and with the search's own values of
# every re-ranked root macro as extra Q targets (selfplay.value_targets). 60 minutes on this
# 2-core machine, checkpointed every iteration (--resume goes on).
#
# Otherwise cpu.yaml: a target network refreshed every 200 steps, simulated sweeps where
# Omega(s) holds only safeties, the policy's own micro tried first, residual heads around
# the mcts player's heuristic Q and default micro, and the search's noisy replays of its
# best candidates in the replay (selfplay.replay_tuples).
name: finetune
net:
  channels: [16, 16, 32, 32, 64, 64]
  dense: 128
  policy_residual: true
  q_residual: true
  q_prior_sigma_deg: 0.3
learner:
  batch: 64
  lr: 3.0e-4
  target_update: 200
  max_next_macros: 6
search:
  alpha: 0.95
  gamma: 0.95
  batch_size: 64
  max_steps: 200
  mean_first: true
selfplay:
  noise: fastfiz
  replay_tuples: 8
  value_targets: true
  games_per_iteration: 8
  max_macros: 8
  sweep: true
train:
  iterations: 10000
  time_budget_s: 3600
  updates_per_iteration: 32
  warmup_tuples: 256
  replay_capacity: 100000
  eval_games: 0
  compare_mcts: false
  seed: 1
  init_from: shipped
