# Arimoto's radial fingertip model (docs/model.md M6), which the paper refutes: force
# pi E d^2 through the fingertip centre, no tangential deformation.  Same schedule
# as sweep.yaml, so the two models can be compared motion by motion.
name: radial
description: "D sweep at mean 6 deg with the radial fingertip model"
effects:
  fingertip_model: radial
schedule:
  hold_s: 1.0
  motions_deg: [[6, 6], [4, 8], [2, 10], [0, 12], [6, 6], [8, 4], [10, 2], [12, 0]]
integrator: {name: radau, rtol: 1.0e-6}
