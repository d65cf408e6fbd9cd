# Family (b): Zone 2, CRAC + dehumidifier; temperature SLA; objective o1.
objective:
  energy_weight: 1.0
  water_weight: 0.0
