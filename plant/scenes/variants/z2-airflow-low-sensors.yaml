# Zone 2 with a 0.7x cooling unit and BMS-grade sensors: 0.1 K and 1.5 %RH white noise, one-step lag.
variant:
  description: zone 2, airflow 0.7x, sensor noise 0.1 K / 1.5 %RH and a one-step lag
  families: [b, c]
  heldout: false
base: zone2
overrides:
  acu:
    design_airflow: {scale: 0.7}
    design_fan_power: {scale: 0.7}
  sensors:
    zone_temperature_noise: {value: 0.1, unit: K}
    zone_humidity_noise: {value: 1.5, unit: "%RH"}
    measurement_lag: {value: 1, unit: steps}
