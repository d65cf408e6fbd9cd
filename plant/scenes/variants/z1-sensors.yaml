# Zone 1 with a real BMS sensor: 0.15 K white noise on the zone temperature and a one-step (15 min) lag.
variant:
  description: zone temperature sensor noise 0.15 K (1 sigma) and a one-step measurement lag
  families: [a, d, e]
  heldout: false
base: zone1
overrides:
  sensors:
    zone_temperature_noise: {value: 0.15, unit: K}
    measurement_lag: {value: 1, unit: steps}
