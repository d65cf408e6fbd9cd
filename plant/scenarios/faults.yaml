name: faults
description: >-
  Three days of family (a) with sensor faults (missing, implausible readings; a gateway sending stale data), a service
  restart and a network outage: the safety layer must fall back and say why, the emulator must ride out the restart and
  run its failsafe (hold the last setpoints until valid_until, then its local law) while the network is down.
days: 3
seed: 2
start_day: 100
zones:
  - {id: hall1-zone1, family: a, mu: {server_units: 125}, psi: {temperature_setpoint: 24.0}}
events:
  - {day: 0.25, type: sensor_fault, zone: hall1-zone1, field: supply_air_temperature, mode: stuck, hours: 2}
  - {day: 0.5, type: sensor_fault, zone: hall1-zone1, field: zone_air_temperature, mode: missing, hours: 2}
  - {day: 1.0, type: sensor_fault, zone: hall1-zone1, field: zone_air_temperature, mode: implausible, hours: 2}
  - {day: 1.5, type: service_restart}
  - {day: 2.0, type: sensor_fault, zone: hall1-zone1, field: it_power, mode: missing, hours: 1}
  - {day: 2.5, type: sensor_fault, zone: hall1-zone1, mode: stale, hours: 1}
  - {day: 2.75, type: network_outage, hours: 1}
