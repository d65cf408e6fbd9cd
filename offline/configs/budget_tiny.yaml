# Budget preset "tiny" (`--budget tiny`): a smoke build in well under a minute of compute per family
# (2 x 2 grid, seconds of PPO). The artefact is valid but its policies are barely trained.
grid:
  n_mu: 2
  n_psi: 2
reward:
  iterations: 1
  candidates: 2
  train_steps: 8000
experts:
  total_steps: 50000
  n_envs: 16
  retries: 0
  distil_failed: true
  baseline_search:
    levels: 3
    refine: 0
    episodes: 1
rollouts:
  seeds: 1
  days: 1
distill:
  seeds: [0]
  epochs: 120
  batch_size: 256
  patience: 30
  val_specs: 2
  dagger_rounds: 1
  dagger_epochs: 5
evaluation:
  heldout_specs: 4
  retrain_experts: 1
