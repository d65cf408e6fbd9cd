name: all-families
description: >-
  Ten days with one zone of every family (a)-(e): SLA changes (temperature and, for (c), humidity), server
  installations, a sensor fault and a service restart that the emulator rides out.
days: 10
seed: 1
start_day: 200
zones:
  - {id: z-a, family: a, mu: {server_units: 120}, psi: {temperature_setpoint: 24.0}}
  - {id: z-b, family: b, mu: {server_units: 105}, psi: {temperature_setpoint: 26.0}}
  - {id: z-c, family: c, mu: {server_units: 130}, psi: {temperature_setpoint: 24.0, humidity_setpoint: 55.0}}
  - {id: z-d, family: d, mu: {server_units: 140}, psi: {temperature_setpoint: 25.0}}
  - {id: z-e, family: e, mu: {server_units: 115}, psi: {temperature_setpoint: 23.0}}
events:
  - {day: 2, type: sla_change, zone: z-a, psi: {temperature_setpoint: 22.5}}
  - {day: 3, type: server_installation, zone: z-b, mu: {server_units: 140}}
  - {day: 4, type: sla_change, zone: z-c, psi: {temperature_setpoint: 25.0, humidity_setpoint: 52.0}}
  - {day: 5, type: sensor_fault, zone: z-d, field: zone_air_temperature, mode: implausible, hours: 3}
  - {day: 6, type: service_restart}
  - {day: 7, type: server_installation, zone: z-e, mu: {server_units: 148}}
  - {day: 8, type: sla_change, zone: z-d, psi: {temperature_setpoint: 23.5}}
