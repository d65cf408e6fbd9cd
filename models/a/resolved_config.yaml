family: a
budget: fast
seed: 0
grid:
  n_mu: 5
  n_psi: 5
env:
  days: 1
  eval_days: 1
  eval_seed: 1000
  plants:
  - nominal
  - z1-airflow-high
  - z1-airflow-low
  - z1-envelope
  - z1-heavy
  - z1-light
  - z1-no-idle-floor
  - z1-sensors
  - z1-server-fans
  initial_spread:
  - -2.0
  - 5.0
  previous_action: true
  plant_context: true
  context_parameters:
  - airflow_per_it_kw
sla:
  temperature_tolerance: 0.1
  humidity_tolerance: 0.5
objective:
  energy_weight: 1.0
  water_weight: 0.0
reward:
  proposer: grammar
  scoring: boundary
  iterations: 3
  candidates: 4
  top_k: 3
  train_steps: 60000
  fixed_source: 'temp_pen = -8.1704 * max(0, abs(zone_air_temperature - temperature_setpoint)
    - (temperature_band - 0.2)) ** 2

    slack = 4 * min(max(zone_air_temperature - temperature_setpoint, -temperature_band),
    temperature_band - 0.2)

    bonus = 0.6523 * (abs(zone_air_temperature - temperature_setpoint) <= temperature_band
    - 0.0168)

    energy = -15.7403 * hvac_power / max(it_power, 1)

    temp_pen + slack + bonus + energy'
  seed: 0
  llm:
    url: null
    model: null
    api_key: null
    timeout_s: 60
    retries: 3
    temperature: 0.8
    max_tokens: 1200
experts:
  algo: ppo
  total_steps: 300000
  n_envs: 16
  distil_failed: false
  retries: 1
  ppo:
    learning_rate: 0.0003
    n_steps: 256
    batch_size: 1024
    n_epochs: 5
    gamma: 0.95
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    log_std_init: -2.0
    net_arch:
    - 64
    - 64
  baseline_search:
    levels: 5
    refine: 2
    episodes: 2
rollouts:
  seeds: 3
  days: 2
  noise_std:
  - 0.0
  - 0.15
  - 0.3
distill:
  seeds:
  - 0
  - 1
  - 2
  - 3
  - 4
  main_hidden:
  - 64
  - 64
  embed_dim: 32
  hyper_hidden:
  - 256
  - 256
  cpn_hidden:
  - 256
  - 256
  epochs: 150
  batch_size: 2048
  lr: 0.001
  weight_decay: 1.0e-05
  patience: 25
  val_specs: 4
  val_seed: 777
  dagger_rounds: 1
  dagger_noise:
  - 0.0
  - 0.15
  dagger_epochs: 40
  select: validation
  select_max_violation: 0.005
  select_fallback: worst_plant
evaluation:
  heldout_specs: 20
  heldout_seed: 4242
  retrain_experts: 8
executor:
  kind: local
  workers: null
  address: null
output:
  dir: models
  max_pool_mb: 5
teacher:
  kind: mpc
  margin: 0.0
  horizon: 16
  block: 16
  replan: 4
  samples: 48
  iters: 4
  elites: 6
  dagger_seeds: 1
