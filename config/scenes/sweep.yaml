# A sweep of the half-difference D at mean angle 6 deg (theta1 = 6 - D, theta2 = 6 + D),
# the reference for Fig. 11 (compare no_tangential.yaml, same schedule) and for the radial model.
name: sweep
description: "D sweep at mean 6 deg under the paper's PID, parallel model with tangential deformation"
schedule:
  hold_s: 1.0
  motions_deg: [[6, 6], [4, 8], [2, 10], [0, 12], [6, 6], [8, 4], [10, 2], [12, 0]]
integrator: {name: radau, rtol: 1.0e-6}
