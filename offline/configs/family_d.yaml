# Family (d): Zone 1 + chiller + tower; temperature SLA; objective o2 (water / WUE).
objective:
  energy_weight: 0.0
  water_weight: 1.0
