# Family (e): as (d); objective o1 + o2 (1 L of water weighted like 0.5 kWh... see water_weight).
objective:
  energy_weight: 1.0
  water_weight: 0.5
