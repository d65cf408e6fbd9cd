# Default offline build configuration (paper section IV, appendix A), validated by
# offline.common.config.BuildConfig (every key required, unknown keys refused). A family file
# (family_<x>.yaml, none needed today), a budget preset, --config FILE and
# `python -m offline build --set key.path=value` override parts of it, in that order.
family: a
budget: default   # preset merged over these defaults (offline/configs/budget_<name>.yaml)
seed: 0
grid:
  n_mu: 5            # mu levels (installed servers)
  n_psi: 5           # psi points (SLA setpoints; several psi dimensions share this many points)
env:
  days: 1            # episode length of training envs (96 x 15-minute steps per day)
  eval_days: 1       # episode length for scoring / quality evaluation
  eval_seed: 1000    # workload/weather seed of evaluation episodes (never a training seed)
  plants: [nominal]  # plants experts train/score/roll out on, cycled over their envs: nominal, training
                     # variants (plant.variants("train")) or scene paths; held-out variants are refused
  initial_spread: [-0.5, 0.5]  # C, initial zone temperature around the setpoint in training and rollouts
  previous_action: false  # the policy also observes the last step's setpoints (previous_<action> inputs)
sla:
  temperature_tolerance: 0.1   # C of mean violation an expert may have and still "meet the SLA"
  humidity_tolerance: 0.5      # %RH (family c)
# objective: scalar objective per spec (lower is better): energy_weight * HVAC energy / IT energy
#   + water_weight * water (L) / IT energy (kWh). Both weights default to the family's own
#   (plant.spec.FamilySpec.objective_weights, docs/plant.md); set objective.<weight> to override them.
reward:
  proposer: grammar  # grammar | llm
  scoring: boundary  # boundary (paper) | interior (ablation "w/o bound": random interior specs)
  iterations: 5
  candidates: 5      # N per iteration
  top_k: 3
  train_steps: 100000  # short-policy PPO steps per (candidate, boundary spec)
  fixed_source: null   # a reward-form source to use as is (skips evolution)
  seed: 0
  llm:
    url: null         # or env DCOPILOT_LLM_URL (an OpenAI-compatible base URL, e.g. http://127.0.0.1:8000/v1)
    model: null       # or env DCOPILOT_LLM_MODEL
    api_key: null     # or env DCOPILOT_LLM_API_KEY
    timeout_s: 60
    retries: 3
    temperature: 0.8
    max_tokens: 1200
experts:
  algo: ppo
  total_steps: 600000
  n_envs: 16
  distil_failed: false  # distil experts that miss their SLA anyway (they are always reported)
  retries: 1          # an expert that misses its SLA is retrained (new seed, 1.5x steps) this many times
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
    net_arch: [64, 64]
  baseline_search:
    levels: 5         # grid levels per action dimension for the best-constant-action search
    refine: 2         # local refinement rounds around the best point
    episodes: 2       # evaluation episodes per candidate action
rollouts:
  seeds: 3            # workload/weather seeds per spec
  days: 2
  noise_std: [0.0, 0.15, 0.3]   # executed-action noise (normalised units); labels are the clean action
distill:
  seeds: [0, 1, 2]    # distillation seeds (all are evaluated; `select` picks the one that ships)
  main_hidden: [64, 64]
  embed_dim: 32
  hyper_hidden: [256, 256]
  cpn_hidden: [256, 256]
  epochs: 200
  batch_size: 2048
  lr: 0.001
  weight_decay: 0.00001
  patience: 25        # early stopping on the held-out validation NLL
  val_specs: 4        # interior specs (off the grid) with their own expert-labelled rollouts for validation
  val_seed: 777
  dagger_rounds: 1    # DAgger: roll out the distilled policies at the grid specs, label with the expert, refit
  dagger_noise: [0.0, 0.15]
  dagger_epochs: 40   # max epochs per DAgger refit (early stopping as above)
  select: validation  # the seed that ships: cheapest that holds the SLA on the validation specs x every
                      # training plant (offline.stages.select); "first" ships seed 0 as before
  select_max_violation: 0.005  # C of mean temperature violation a seed may have there (humidity 5x in %RH)
  select_fallback: worst_plant  # none within it: the seed whose worst training plant is least violated ships
evaluation:
  heldout_specs: 20
  heldout_seed: 4242
  retrain_experts: 8   # held-out specs that also get a freshly trained expert (the oracle)
executor:
  kind: local          # local | ray
  workers: null        # default: all cores
  address: null        # ray cluster address (null: start a local ray)
output:
  dir: models
  max_pool_mb: 5      # the trajectory pool is copied into the artefact when at most this size
teacher:                # who labels the pools (offline/stages/teacher.py)
  kind: experts         # experts (PPO experts, the paper) | mpc (MPC on each training plant; no experts)
  margin: 0.15          # C inside the band edge the MPC plans to (sensor noise and the student's error)
  horizon: 16           # MPC look-ahead, steps
  block: 16             # steps per constant action of a plan
  replan: 4             # steps between plans
  samples: 48           # CEM samples per iteration
  iters: 4
  elites: 6
  dagger_seeds: 1       # episode seeds per spec of each DAgger round with the MPC teacher
