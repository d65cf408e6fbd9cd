# Zone 2 with server fans and steep leakage: fans 0.1 kW per server at full speed ramping 7 %/K above a
# 24 C inlet, +7.5 %/K above 24 C (with the fans ~7.7 %/K at 24 C), a 45 % idle floor, a light room
# (0.6x mass) and a one-step-lagged zone sensor. Leakage and fans amplify the daily load swing at a 27 C
# setpoint by ~1.3x, so the CRAC is 1.3x nominal: at 1.0x no constant action holds 150 servers at 27 C.
variant:
  description: zone 2, server fans, +7.5 %/K above 24 C, 45 % idle floor, 0.6x mass, 1.3x CRAC, one-step lag
  families: [b, c]
  heldout: true
base: zone2
overrides:
  room:
    mass_heat_capacity: {scale: 0.6}
  acu:
    design_airflow: {scale: 1.3}
    design_fan_power: {scale: 1.3}
  rack:
    server_idle_power: {value: 0.45, unit: kW}
    inlet_sensitivity: {value: 0.075, unit: 1/K}
    inlet_reference_temperature: {value: 24.0, unit: C}
    fan_power: {value: 0.1, unit: kW}
    fan_ramp_start: {value: 24.0, unit: C}
    fan_ramp: {value: 0.07, unit: 1/K}
  sensors:
    measurement_lag: {value: 1, unit: steps}
