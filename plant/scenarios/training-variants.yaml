name: training-variants
description: >-
  Seven Tampa summer days with one zone on the nominal scene and on four of family a's training variants:
  where the online mu estimator (service.telemetry.mu_vector) may be examined and tuned; the held-out
  scenario only measures it (scripts/eval_mu_online.py).
days: 7
seed: 2
start_day: 180
zones:
  - {id: t-nominal, family: a, mu: {server_units: 120}, psi: {temperature_setpoint: 24.0}}
  - {id: t-airflow-low, family: a, variant: z1-airflow-low, mu: {server_units: 120}, psi: {temperature_setpoint: 24.0}}
  - {id: t-no-idle, family: a, variant: z1-no-idle-floor, mu: {server_units: 120}, psi: {temperature_setpoint: 24.0}}
  - {id: t-heavy, family: a, variant: z1-heavy, mu: {server_units: 120}, psi: {temperature_setpoint: 25.0}}
  - {id: t-fans, family: a, variant: z1-server-fans, mu: {server_units: 120}, psi: {temperature_setpoint: 24.0}}
events: []
