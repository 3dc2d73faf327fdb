# HARD CASE (degenerate geometry): the grasp from zero initial deformation with gravity on.
# At t = 0 (Fig. 9(a)) d_n = 0: the pads have zero normal and tangential stiffness, the
# energies' max(d_n, 0) is at its kink and the object starts in free fall.  The joints are
# prescribed (minimum-jerk ramp 0 -> 6 deg in 50 ms, then fixed), so after the ramp no work
# is put in and T + U must not grow.
# Expected: radau, bdf, rosenbrock_w2 (1 ms) run to the end; the object is caught, oscillates, and
# settles on the equilibrium of (6, 6) deg (y = 72.73 mm).
name: zero_deformation_gravity
description: "Prescribed joints 0 -> 6 deg in 50 ms from zero deformation, gravity on"
effects:
  gravity: true
  finger_dynamics: false
  controller: none
schedule:
  ramp_s: 0.05
  motions_deg:
    - {theta_deg: [6, 6], hold_s: 0.6}
integrator:
  name: radau
  rtol: 1.0e-6
