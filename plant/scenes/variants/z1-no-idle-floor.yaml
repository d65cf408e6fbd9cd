# Zone 1 with energy-proportional servers: no idle floor (IT power = peak x utilisation).
# With no idle floor the IT load swings twice as much over a day (utilisation 0.4 -> 0.9 moves the power
# by the full peak, not half of it), so the servers are 0.8 kW peak and the CRAC is sized at 1.3x nominal
# airflow: less cannot hold the 2 K band with one constant action at 150 servers (tests/plant/
# test_feasibility.py). Inlet-temperature sensitivity is left to the other variants for the same reason.
variant:
  description: IT power proportional to utilisation (0 % idle floor, 0.8 kW peak), CRAC 1.3x airflow
  families: [a, d, e]
  heldout: false
base: zone1
overrides:
  rack:
    server_idle_power: {value: 0.0, unit: kW}
    server_peak_power: {value: 0.8, unit: kW}
  acu:
    design_airflow: {scale: 1.3}
    design_fan_power: {scale: 1.3}
