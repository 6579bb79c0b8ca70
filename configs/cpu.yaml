# A laptop: the paper's algorithm with a smaller network, fewer trials and a smaller replay,
# under the computer-pool tournaments' execution noise (fastfiz).
# Beyond the paper (documented in docs/learning.md): a target network is refreshed every 200
# steps; where Omega(s) holds only safeties a simulated sweep adds the pots it finds
# (selfplay.sweep), the policy's own micro being tried first (search.mean_first), as the mcts
# player does; the heads are residuals around the mcts player's heuristic Q and default micro
# (an untrained net plays like mcts); and the search's noisy replays of its best candidates
# feed the replay (selfplay.replay_tuples), not only the shot played. Since session 14 (issue
# 16's throughput, docs/learning.md): the search values the positions its trials leave by the
# learned run-out value (selfplay.value) and Q learns toward the same values
# (learner.bootstrap), so the net runs on the roots only; and the Adam steps run in a learner
# process beside self-play (train.async_updates), at most 32 per 8 games.
name: cpu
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
  bootstrap: value
search:
  alpha: 0.95
  gamma: 0.95
  batch_size: 32
  max_steps: 40
  max_trials: 160
  mean_first: true
selfplay:
  noise: fastfiz
  replay_tuples: 8
  games_per_iteration: 8
  # An iteration's 8 games side by side: their searches' simulations and network passes
  # merged (1.24x games/hour on this 2-core CPU, bench_learn; more on a GPU).
  side_by_side: 8
  max_macros: 6
  sweep: true
  # The paper's spread: the players' wider default under noise (2) was measured at mcts's
  # budget; at this small search (at most 160 trials) the demo's net ran out 10.0% with it
  # against 14.5% with 1 on 200 tuning games (p = 0.19), so self-play keeps 1 here.
  explore: 1
  value: runout
train:
  iterations: 10000
  time_budget_s: 180
  updates_per_iteration: 32
  async_updates: true
  # A checkpoint holds the replay (49 MB at 100,000 tuples, 0.7 s to write here): after every
  # iteration (1.1 s of games) it took 28% of a 25-minute run. A kill loses at most 10.
  checkpoint_every: 10
  warmup_tuples: 256
  replay_capacity: 100000
  eval_games: 40
  compare_mcts: true
  seed: 0
