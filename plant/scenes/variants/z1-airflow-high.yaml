# Zone 1 with an oversized cooling unit: 1.3x the nominal airflow (fan sized to match).
variant:
  description: cooling-unit airflow 1.3x nominal per kW of IT (oversized CRAC; warmer supply air suffices)
  families: [a, d, e]
  heldout: false
base: zone1
overrides:
  acu:
    design_airflow: {scale: 1.3}
    design_fan_power: {scale: 1.3}
