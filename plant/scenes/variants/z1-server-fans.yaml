# Zone 1 with modelled server fans and a high idle floor: fans (0.1 kW per server at full speed, 30 %
# minimum speed) ramp 7 %/K above a 24 C inlet, so IT power rises with the zone temperature through the fans
# (cube law) and through leakage (+2 %/K above 22 C); the idle floor is 60 % of peak.
variant:
  description: server fans ramping above 24 C inlet, leakage +2 %/K above 22 C, idle floor 60 % of peak
  families: [a, d, e]
  heldout: false
base: zone1
overrides:
  rack:
    server_idle_power: {value: 0.6, unit: kW}
    inlet_sensitivity: {value: 0.02, unit: 1/K}
    inlet_reference_temperature: {value: 22.0, unit: C}
    fan_power: {value: 0.1, unit: kW}
    fan_min_speed: {value: 0.3, unit: "1"}
    fan_ramp_start: {value: 24.0, unit: C}
    fan_ramp: {value: 0.07, unit: 1/K}
