# HARD CASE (singular release, found by test/core/test_properties.py): a PID grasp at 6 deg
# is released to (0, 0) deg with gravity on, K_P = 150 N*m/rad (x0.5), K_D = 9.9.
# Stresses: the joints return to the undeformed contact while the object's weight still
# hangs on the pads.  Unlike contact_opens.yaml (prescribed joints opening the contact:
# dn < -delta_c, a validity exit), the PID brings d_n to 0 from above and holds it there:
# the normal force and the pads' stiffness (2 pi E d_n) vanish while the tangential load
# (m g) stays, the friction ratio diverges (the model has no friction limit, docs/model.md §9)
# and the equations are singular.
# Expected: every stiff integrator stops at the same time with quantity "integrator",
# fingertip "right", the message saying the contact is about to open and the model is
# singular (not "try another integrator"): measured bdf at t = 0.91099 s (3 s wall),
# rodas4 at 0.91132 s (1e6 steps, 6.5 s wall), lsoda at 0.91101 s (its steps stall at
# 1e-14-1e-13 s without scipy reporting failure; simulate() stops it after 100 steps below
# 1e-12 s: 39 s wall on a loaded machine).
name: release_under_gravity
description: "PID grasp 6 deg released to 0 deg with gravity: d_n -> 0 under load"
pid:
  p: 150.0          # N*m/rad
  d: 9.8995         # N*m*s/rad (14 * sqrt(0.5))
  i: 0.0
effects:
  gravity: true
schedule:
  hold_s: 0.5
  motions_deg:
    - [6, 6]
    - [0, 0]
integrator:
  name: bdf
  rtol: 1.0e-6
