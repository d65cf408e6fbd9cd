# Zone 1 as a heavy room: raised-floor slab and dense racks, 3x the thermal capacity of air and mass.
variant:
  description: room air (furnishings) and equipment/structure thermal capacity 3x nominal (slow zone)
  families: [a, d, e]
  heldout: false
base: zone1
overrides:
  room:
    air_capacity_multiplier: {scale: 3.0}
    mass_heat_capacity: {scale: 3.0}
