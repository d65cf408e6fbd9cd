# Budget preset "fast" (`--budget fast`): what fits all five families on a 2-core machine in ~100 min
# (measured, docs/offline.md). Same 5 x 5 grid; fewer reward-evolution iterations/candidates and shorter
# PPO runs than the paper-sized defaults.
reward:
  iterations: 3
  candidates: 4
  train_steps: 60000
experts:
  total_steps: 300000
distill:
  epochs: 150
