# Zone 1 with a weaker cooling coil and water side: coil contact factor 0.8 (nominal 0.92) and apparatus
# dew point 3.5 K above chilled water (nominal 2), a less efficient chiller (Carnot fraction 0.45) and a
# smaller cooling tower (NTU 0.8, 0.8x airflow), so cold supply air and cool condenser water cost more.
variant:
  description: coil capacity down (CF 0.8, ADP +3.5 K), chiller Carnot fraction 0.45, smaller tower
  families: [a, d, e]
  heldout: true
base: zone1
overrides:
  acu:
    coil_max_contact_factor: {value: 0.8, unit: "1"}
    coil_adp_approach: {value: 3.5, unit: K}
  chiller:
    carnot_efficiency: {value: 0.45, unit: "1"}
  tower:
    ntu_design: {value: 0.8, unit: "1"}
    design_airflow: {scale: 0.8}
