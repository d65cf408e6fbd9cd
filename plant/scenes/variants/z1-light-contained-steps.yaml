# Zone 1 as the real sites of issue 24 are built, and as none of our training scenes is: a nearly
# air-only room (effective thermal capacity 3.15 MJ/K, 0.05x nominal: 1.6x air, 0.3 MJ/K equipment and
# structure; a zone time constant of one to two minutes), a contained cold aisle (rack inlet = supply +
# 10 % recirculated zone air) with servers whose power rises 8 %/K of inlet above 23 C and no idle floor
# (IT power doubles from 0.5 to 1.0 utilisation), a step load schedule (0.5 -> 0.75 at 07:00 -> 1.0 at
# 09:00, and a 0.5 step back down to 0.5 at 18:00, plus one 2-hour +0.25 batch job a day), and cooling
# sized at 4.6x the IT design load (2x airflow and fan, coil and chiller 552 kW). The 60 s sub-step is
# divided by 4 (15 s) for the fast room.
# Deliberately outside the training range of mu (extrapolation): the bench for a site unlike our scenes.
variant:
  description: light (0.05x C), contained aisle (r 0.1, 8 %/K above 23 C), step loads, cooling 4.6x IT; direct
  families: [a, d, e]
  heldout: true
  extrapolation: true
base: zone1
overrides:
  room:
    air_capacity_multiplier: {value: 1.6, unit: "1"}   # furnishings with the air: 2.85 MJ/K
    mass_heat_capacity: {value: 0.3, unit: MJ/K}        # a 7.5 s node: the room is nearly air only
    rack_inlet_recirculation: {value: 0.1, unit: "1"}
    substep_divisor: {value: 4, unit: "1"}
  rack:
    server_idle_power: {value: 0.0, unit: kW}
    inlet_sensitivity: {value: 0.08, unit: 1/K}
    inlet_reference_temperature: {value: 23.0, unit: C}
  acu:
    design_airflow: {scale: 2.0}
    design_fan_power: {scale: 2.0}
    coil_capacity: {value: 552, unit: kW}
  chiller:
    capacity: {value: 552, unit: kW}
  workload:
    profile: {value: steps, unit: profile}
    step_hours: {value: [0, 7, 9, 18], unit: h}
    step_levels: {value: [0.5, 0.75, 1.0, 0.5], unit: "1"}
    batch_jobs_per_day: {value: 1.0, unit: 1/day}
    batch_utilisation: {value: 0.25, unit: "1"}
    batch_hours: {value: 2, unit: h}
