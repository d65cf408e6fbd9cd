# Zone 1 with a much weaker cooling coil: coil contact factor 0.76 (nominal 0.92) and apparatus dew point
# 4.5 K above chilled water (nominal 2). At 14 C chilled water and 25 C return air the coil can reach 20.1 C
# supply air where the nominal coil reaches 16.7 C, so the chilled-water setpoint that saves chiller energy
# on the nominal plant overheats the zone here. A training variant for the chilled-water families: with it
# the nominal and training coils bracket the held-out z1-weak-coil (CF 0.8, ADP +3.5 K), whose chiller and
# tower also differ and stay unseen. Not for family a: it has no chilled-water setpoint to learn.
variant:
  description: coil capacity well down (CF 0.76, ADP +4.5 K), chiller and tower nominal
  families: [d, e]
  heldout: false
base: zone1
overrides:
  acu:
    coil_max_contact_factor: {value: 0.76, unit: "1"}
    coil_adp_approach: {value: 4.5, unit: K}
