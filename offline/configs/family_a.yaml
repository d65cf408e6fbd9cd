# Family (a): Zone 1, one CRAC; temperature SLA; objective o1 (HVAC power / PUE).
objective:
  energy_weight: 1.0
  water_weight: 0.0
