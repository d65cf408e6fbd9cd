name: held-out-variants
description: >-
  Seven Tampa summer days with one zone on each held-out plant variant (the light, contained-aisle, step-loaded room of issue 24 in both integration modes) (plant.variants("heldout")): the
  service meets plants it was never trained or tuned on, through an SLA change and a server installation.
  Evaluation only: nothing may train, tune or select on these zones.
days: 7
seed: 2
start_day: 180
zones:
  - {id: v-independent, family: a, variant: z1-independent, mu: {server_units: 120}, psi: {temperature_setpoint: 24.0}}
  - {id: v-combined, family: a, variant: z1-combined, mu: {server_units: 130}, psi: {temperature_setpoint: 25.0}}
  - {id: v-weak-coil, family: e, variant: z1-weak-coil, mu: {server_units: 125}, psi: {temperature_setpoint: 24.0}}
  - {id: v-fans, family: c, variant: z2-fans, mu: {server_units: 120}, psi: {temperature_setpoint: 24.0, humidity_setpoint: 55.0}}
  # issue 24's real site: light, contained-aisle, step-loaded room, direct and with the site's own fan loop
  - {id: v-light-steps, family: a, variant: z1-light-contained-steps, mu: {server_units: 120}, psi: {temperature_setpoint: 24.0}}
  - {id: v-light-steps-sup, family: a, variant: z1-light-contained-steps-supervisory, mu: {server_units: 120}, psi: {temperature_setpoint: 24.0}}
events:
  - {day: 3, type: sla_change, zone: v-independent, psi: {temperature_setpoint: 26.0}, reason: "held-out plant: SLA change"}
  - {day: 4, type: server_installation, zone: v-combined, mu: {server_units: 145}}
  - {day: 5, type: sla_change, zone: v-fans, psi: {temperature_setpoint: 23.0, humidity_setpoint: 52.0}, reason: "held-out plant: SLA change"}
