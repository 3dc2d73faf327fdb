# HARD CASE (grasp loss by friction): a PID grasp at 6 deg moved to an asymmetric (10, 2) deg
# with gravity on, the pads' friction coefficient mu = 0.2 (validity.mu).
# Stresses: the friction demand |lamN|/lamH of the pads grows while the object turns; the
# rolling constraint holds it by friction without limit (docs/model.md §9), so beyond mu a
# real pad would slip.  The same scene without mu runs to the end (max_friction_ratio of
# motion 2 0.29, above 0.2).
# Expected: with on_grasp_loss: stop (the default) the run stops with quantity "friction"
# at the first sample where the demand exceeds mu; with release the object falls from
# there and the fingers go on to (10, 2) deg.
name: friction_limit
description: "PID grasp 6 deg moved to (10, 2) deg, mu = 0.2: the pads' friction is exceeded"
pid:
  p: 300.0          # N*m/rad
  d: 14.0           # N*m*s/rad
  i: 0.0
effects:
  gravity: true
schedule:
  hold_s: 0.5
  motions_deg:
    - [6, 6]
    - [10, 2]
validity:
  mu: 0.2
