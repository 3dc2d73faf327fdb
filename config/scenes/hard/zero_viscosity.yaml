# HARD CASE (degenerate geometry): viscosity zero (c_n = c_t = 0).
# The only dissipation left is the Baumgarte stabilisation; the massless deformation
# coordinates follow the constraints algebraically.  Prescribed joints ramp to 6 deg in
# 0.1 s and stay: afterwards no work is put in, and T + U must be conserved up to the
# integrator's numerical damping (it must never grow).
# Expected: radau, bdf, rosenbrock_w2 (1 ms) run to the end; the object oscillates about the
# equilibrium of (6, 6) deg with (almost) no decay.
name: zero_viscosity
description: "Prescribed joints at 6 deg, c_n = c_t = 0"
gripper:
  c_n: 0.0          # N*s/m
  c_t: 0.0          # N*s/m
effects:
  finger_dynamics: false
  controller: none
schedule:
  ramp_s: 0.1
  motions_deg:
    - {theta_deg: [6, 6], hold_s: 0.5}
integrator:
  name: radau
  rtol: 1.0e-6
