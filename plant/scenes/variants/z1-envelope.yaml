# Zone 1 in a poorly insulated shell: envelope UA 2x nominal (roof/wall exposure) and 2x the infiltration,
# so the Tampa outdoor air is a real share of the load and the load follows the weather. 3x UA cannot hold
# the 27 C setpoint at 150 servers with one constant action (day-night swing on top of the workload's).
variant:
  description: envelope UA 2x and infiltration 2x nominal (weather-driven load)
  families: [a, d, e]
  heldout: false
base: zone1
overrides:
  room:
    envelope_ua: {scale: 2.0}
    outdoor_air_flow: {scale: 2.0}
