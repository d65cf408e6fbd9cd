# Zone 2 with steep server leakage: +8 %/K of inlet above 24 C (the top of the range) and a 40 % idle floor.
# The leakage amplifies the daily load swing at a 27 C setpoint, so the CRAC is 1.3x nominal: at 1.0x no
# constant action holds 150 servers at 27 C.
variant:
  description: zone 2, +8 %/K of inlet above 24 C, 40 % idle floor, 1.3x CRAC
  families: [b, c]
  heldout: false
base: zone2
overrides:
  rack:
    server_idle_power: {value: 0.4, unit: kW}
    inlet_sensitivity: {value: 0.08, unit: 1/K}
    inlet_reference_temperature: {value: 24.0, unit: C}
  acu:
    design_airflow: {scale: 1.3}
    design_fan_power: {scale: 1.3}
