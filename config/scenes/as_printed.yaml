# Table II with the tangential coupling as the paper prints it (sigma = +1, docs/model.md M5),
# for comparison with the corrected default (table2.yaml).
name: as_printed
description: "Table II with tangential_coupling: as_printed (sigma = +1)"
effects:
  tangential_coupling: as_printed
integrator: {name: radau, rtol: 1.0e-6}
