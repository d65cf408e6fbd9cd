# Zone 2: a humid-climate server room with a CRAC and a humidity unit (task families b, c).
# Every parameter is {value, unit}; the loader (plant/scene.py) checks names, units and ranges.
building:
  name: DCoPilot reference hall, Zone 2
  site:
    weather_file: USA_FL_Tampa.Intl.AP.722110_TMY3.epw
  rooms:
    - name: zone2
      air_volume: {value: 1500, unit: m3}
      air_capacity_multiplier: {value: 1.0, unit: "1"}          # furnishings belong to the mass node
      mass_heat_capacity: {value: 60, unit: MJ/K}              # servers, racks, slab (equipment/structure node)
      mass_air_conductance: {value: 40, unit: kW/K}
      it_heat_to_air_fraction: {value: 0.6, unit: "1"}          # server exhaust heat straight into room air
      envelope_ua: {value: 0.6, unit: kW/K}
      outdoor_air_flow: {value: 0.3, unit: kg/s}                # ventilation air (humid)
      racks:
        - name: rack-row-A
          count: {value: 10, unit: racks}
          servers_per_rack: {value: 12, unit: servers}         # design; mu rescales this
          server_idle_power: {value: 0.5, unit: kW}
          server_peak_power: {value: 1.0, unit: kW}
          inlet_sensitivity: {value: 0.0, unit: 1/K}            # leakage: power x (1 + s max(0, T_inlet - T_ref))
          inlet_reference_temperature: {value: 24.0, unit: C}
          fan_power: {value: 0.0, unit: kW}                     # server fans at full speed (0: not modelled)
      sensors:                                                  # what the controller reads (ideal here)
        zone_temperature_noise: {value: 0.0, unit: K}
        zone_humidity_noise: {value: 0.0, unit: "%RH"}
        measurement_lag: {value: 0, unit: steps}
      acus:
        - name: crac-1
          design_airflow: {value: 25, unit: kg/s}
          design_fan_power: {value: 15, unit: kW}
          min_airflow_fraction: {value: 0.3, unit: "1"}
          coil_max_contact_factor: {value: 0.92, unit: "1"}
          coil_adp_approach: {value: 2.0, unit: K}              # apparatus dew point above chilled water
      dehumidifiers:
        - name: humidity-unit-1
          airflow: {value: 1.6, unit: kg/s}
          contact_factor: {value: 0.85, unit: "1"}
          evaporator_temperature: {value: 6.0, unit: C}
          rated_power: {value: 4.0, unit: kW}
          humidifier_capacity: {value: 25.0, unit: kg/h}
          humidifier_power: {value: 2.0, unit: kW}
  plant:
    chilled_water_reset_offset: {value: 6.0, unit: K}          # families a-c: chw setpoint = supply setpoint - offset
    chillers:
      - name: chiller-1
        capacity: {value: 320, unit: kW}
        carnot_efficiency: {value: 0.55, unit: "1"}
        evaporator_approach: {value: 2.0, unit: K}
        condenser_approach: {value: 2.0, unit: K}
        part_load_coefficient: {value: 0.1, unit: "1"}
        min_lift: {value: 8.0, unit: K}
        chilled_water_min: {value: 5.0, unit: C}
        chilled_water_max: {value: 18.0, unit: C}
    pumps:
      - name: chw-pump
        loop: {value: chilled, unit: loop}
        design_flow: {value: 12, unit: kg/s}
        design_power: {value: 4.0, unit: kW}
        min_flow_fraction: {value: 0.3, unit: "1"}
      - name: cw-pump
        loop: {value: condenser, unit: loop}
        design_flow: {value: 8, unit: kg/s}
        design_power: {value: 2.5, unit: kW}
        min_flow_fraction: {value: 1.0, unit: "1"}
    towers:
      - name: tower-1
        design_airflow: {value: 14, unit: kg/s}
        design_fan_power: {value: 5.5, unit: kW}
        ntu_design: {value: 1.2, unit: "1"}
        ntu_airflow_exponent: {value: 0.6, unit: "1"}
        natural_draft_fraction: {value: 0.12, unit: "1"}
        drift_fraction: {value: 0.0002, unit: "1"}              # of circulating water
        cycles_of_concentration: {value: 4.0, unit: "1"}
        default_fan_speed: {value: 0.6, unit: "1"}              # families a-c (not actuated)
