name: smoke
description: Two days of family (a) with an SLA change and a server installation (used by the tests).
days: 2
seed: 3
start_day: 180
zones:
  - {id: hall1-zone1, family: a, mu: {server_units: 110}, psi: {temperature_setpoint: 25.0}}
events:
  - {day: 0.5, type: sla_change, zone: hall1-zone1, psi: {temperature_setpoint: 23.0}}
  - {day: 1.0, type: server_installation, zone: hall1-zone1, mu: {server_units: 145}}
