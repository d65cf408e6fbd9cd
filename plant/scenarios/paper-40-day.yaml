name: paper-40-day
description: >-
  The paper's 40-day operation (section V-B3), family (a): a tenant's SLA moves from 25 C to 23 C on day 14
  and 35 servers are installed on day 28. DCoPilot regenerates its policy at once (SLA) and from telemetry
  alone (servers); the retraining baseline keeps the old policy for its retraining window.
days: 40
seed: 0
start_day: 160
zones:
  - {id: hall1-zone1, family: a, mu: {server_units: 110}, psi: {temperature_setpoint: 25.0}}
events:
  - {day: 14, type: sla_change, zone: hall1-zone1, psi: {temperature_setpoint: 23.0}, reason: "tenant SLA renegotiated"}
  - {day: 28, type: server_installation, zone: hall1-zone1, mu: {server_units: 145}}
