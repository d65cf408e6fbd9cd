# Zone 1 sized like the independent chilled-water plant of issue 10: 0.13 kg/s of supply air per server
# (0.13 x 120 design servers = 15.6 kg/s; nominal 25 kg/s = 0.21 kg/s per server), no idle floor, and
# server power rising 6.7 %/K of inlet temperature above 20 C.
# The per-server power is the free parameter: with no idle floor and 6.7 %/K the daily load swing
# (utilisation 0.4 -> 0.9, amplified up to 1.5x at a 27 C inlet) must stay within what one constant action
# holds in a 2 K band at 15.6 kg/s, which bounds the servers at about 0.3 kW peak (1U web/storage class).
variant:
  description: 0.13 kg/s supply air per server, no idle floor, +6.7 %/K of inlet above 20 C, 0.3 kW servers
  families: [a, d, e]
  heldout: true
base: zone1
overrides:
  acu:
    design_airflow: {value: 15.6, unit: kg/s}
    design_fan_power: {scale: 0.624}
  rack:
    server_idle_power: {value: 0.0, unit: kW}
    server_peak_power: {value: 0.3, unit: kW}
    inlet_sensitivity: {value: 0.067, unit: 1/K}
    inlet_reference_temperature: {value: 20.0, unit: C}
