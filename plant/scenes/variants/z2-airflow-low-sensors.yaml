# Zone 2, a light room (0.5x equipment/structure capacity) with a 0.8x cooling unit and BMS-grade sensors:
# 0.1 K and 1.5 %RH white noise, one-step lag.
# 0.7x cannot hold 60 %RH at 150 servers and 22 C: its colder supply air condenses more moisture than the
# humidifier restores, so the room dries below 55 %RH with any constant action.
variant:
  description: zone 2, airflow 0.8x, mass 0.5x, sensor noise 0.1 K / 1.5 %RH and a one-step lag
  families: [b, c]
  heldout: false
base: zone2
overrides:
  room:
    mass_heat_capacity: {scale: 0.5}
  acu:
    design_airflow: {scale: 0.8}
    design_fan_power: {scale: 0.8}
  sensors:
    zone_temperature_noise: {value: 0.1, unit: K}
    zone_humidity_noise: {value: 1.5, unit: "%RH"}
    measurement_lag: {value: 1, unit: steps}
