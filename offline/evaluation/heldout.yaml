# Fixed held-out specifications of the evaluation (issue 6). Every point lies strictly inside the envelope
# (2 % of each range away from its bounds) and off the 5 x 5 training grid (at least 5 % of one range away
# from every grid point, L-inf in normalised units); tests/offline/evaluation checks both. The protocol adds
# seeded random draws with the same constraints (offline/evaluation/protocol.py).
# Families a, b, d, e: mu = server_units, psi = temperature_setpoint. Family c adds humidity_setpoint.
common:
  - {server_units: 105, temperature_setpoint: 22.6}
  - {server_units: 118, temperature_setpoint: 26.3}
  - {server_units: 131, temperature_setpoint: 23.8}
  - {server_units: 144, temperature_setpoint: 25.2}
  - {server_units: 108, temperature_setpoint: 24.9}
  - {server_units: 127, temperature_setpoint: 22.4}
  - {server_units: 141, temperature_setpoint: 26.6}
  - {server_units: 121, temperature_setpoint: 25.0}
c_humidity_setpoint: [52.5, 57.0, 54.0, 58.5, 51.2, 56.3, 53.4, 59.0]
