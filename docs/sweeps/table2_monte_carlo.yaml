# Table II under parameter uncertainty: E 5 %, c_n 10 %, object mass 5 % (standard
# deviations, independent; table2_uncertainty.json, the identification result's schema).
scene: table2
compute: simulate
batch: 4
samples:
  n: 300
  seed: 2
  normal: {from: table2_uncertainty.json}
