# Zone 1 as a small, light room: half the air volume and half the equipment/structure heat capacity.
variant:
  description: room air and equipment/structure thermal capacity 0.5x nominal (fast, twitchy zone)
  families: [a, d, e]
  heldout: false
base: zone1
overrides:
  room:
    air_volume: {scale: 0.5}
    mass_heat_capacity: {scale: 0.5}
