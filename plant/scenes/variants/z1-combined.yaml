# Zone 1 differing in several ways at once, as a real site does: 0.9x airflow, 2x thermal capacity,
# +5 %/K of inlet above 22 C, and a noisy (0.1 K), one-step-lagged zone sensor. 0.8x airflow or a 40 %
# idle floor on top of the leakage cannot hold 150 servers at 27 C with one constant action.
variant:
  description: 0.9x airflow, 2x thermal capacity, +5 %/K above 22 C, 0.1 K noise and one-step lag
  families: [a, d, e]
  heldout: true
base: zone1
overrides:
  acu:
    design_airflow: {scale: 0.9}
    design_fan_power: {scale: 0.9}
  room:
    air_capacity_multiplier: {scale: 2.0}
    mass_heat_capacity: {scale: 2.0}
  rack:
    inlet_sensitivity: {value: 0.05, unit: 1/K}
    inlet_reference_temperature: {value: 22.0, unit: C}
  sensors:
    zone_temperature_noise: {value: 0.1, unit: K}
    measurement_lag: {value: 1, unit: steps}
