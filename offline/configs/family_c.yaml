# Family (c): Zone 2; temperature and humidity SLA; objective o1.
objective:
  energy_weight: 1.0
  water_weight: 0.0
