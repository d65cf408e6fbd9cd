# Zone 1 with energy-proportional servers: no idle floor (IT power = peak x utilisation) and a steep
# leakage curve, +7 %/K of inlet above 24 C.
# With no idle floor the IT load swings twice as much over a day (utilisation 0.4 -> 0.9 moves the power
# by the full peak, not half of it) and leakage amplifies it at a 27 C setpoint, so the servers are 0.6 kW
# peak and the CRAC 1.3x nominal (0.45 kg/s per kW of peak IT, the top of the training range): with 1 kW
# servers no constant action holds the 2 K band at 150 servers (tests/plant/test_feasibility.py).
variant:
  description: IT power proportional to utilisation (0 % idle floor, 0.6 kW peak), +7 %/K above 24 C, 1.3x CRAC
  families: [a, d, e]
  heldout: false
base: zone1
overrides:
  rack:
    server_idle_power: {value: 0.0, unit: kW}
    server_peak_power: {value: 0.6, unit: kW}
    inlet_sensitivity: {value: 0.07, unit: 1/K}
    inlet_reference_temperature: {value: 24.0, unit: C}
  acu:
    design_airflow: {scale: 1.3}
    design_fan_power: {scale: 1.3}
