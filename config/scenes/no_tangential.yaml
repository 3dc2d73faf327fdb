# Fig. 11: the parallel model without tangential deformation (state has no d_t).
# Same schedule as sweep.yaml.  (Table II itself leaves this model's validity at
# motion 2: the cap edge angle passes 90 deg, see `soft-gripper predict`.)
name: no_tangential
description: "D sweep at mean 6 deg, parallel model WITHOUT tangential deformation (Fig. 11)"
effects:
  tangential_deformation: false
schedule:
  hold_s: 1.0
  motions_deg: [[6, 6], [4, 8], [2, 10], [0, 12], [6, 6], [8, 4], [10, 2], [12, 0]]
integrator: {name: radau, rtol: 1.0e-6}
