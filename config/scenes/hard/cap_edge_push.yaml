# HARD CASE (grasp loss at the cap edge): a PID grasp at 6 deg pushed to an asymmetric
# (20, 6) deg with gravity on (no stable grasp exists there: the right pad's flattened cap
# would pass the hemisphere's edge).
# Stresses: the right fingertip's |theta_p| + arccos(1 - d_n/a) grows towards 90 deg while the
# object turns; beyond it the closed forms of (M5) end (docs/model.md §9).
# Expected: with on_grasp_loss: stop (the default) rodas4 stops with quantity cap_edge_angle,
# fingertip right, in motion 2 (measured t = 0.3713 s, 0.13 s CPU); with release the object
# falls from there with its velocity at the release (turning), lands on the floor within
# motion 2, and the fingers go on to (20, 6) deg without it.
name: cap_edge_push
description: "PID grasp 6 deg pushed to (20, 6) deg: the right pad reaches its cap edge"
pid:
  p: 300.0          # N*m/rad
  d: 14.0           # N*m*s/rad
  i: 0.0
effects:
  gravity: true
schedule:
  hold_s: 0.3
  motions_deg:
    - [6, 6]
    - [20, 6]
integrator:
  name: rodas4
  rtol: 1.0e-6
