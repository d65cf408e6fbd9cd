# Zone 2 as a heavy, leaky hall: 2x thermal capacity, 3x envelope UA and 1.5x humid ventilation air.
variant:
  description: zone 2, thermal capacity 2x, envelope UA 3x, ventilation 1.5x (more latent load)
  families: [b, c]
  heldout: false
base: zone2
overrides:
  room:
    air_capacity_multiplier: {scale: 2.0}
    mass_heat_capacity: {scale: 2.0}
    envelope_ua: {scale: 3.0}
    outdoor_air_flow: {scale: 1.5}
