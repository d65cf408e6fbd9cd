# Zone 1 with an undersized cooling unit: 0.6x the nominal airflow per kW of IT (fan sized to match).
# 0.5x cannot hold the top load corner (150 servers, 22 C) with any constant action: removing ~140 kW
# within the 12 C supply limit needs more than 0.5 x 25 kg/s, so the low end of the range is 0.6x.
variant:
  description: cooling-unit airflow 0.6x nominal per kW of IT (undersized CRAC; supply air must run colder)
  families: [a, d, e]
  heldout: false
base: zone1
overrides:
  acu:
    design_airflow: {scale: 0.65}
    design_fan_power: {scale: 0.65}
