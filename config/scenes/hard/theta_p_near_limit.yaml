# HARD CASE (degenerate geometry): the cap edge approaching the validity limit.
# Prescribed joints at (11.5, 11.5) deg: d_n = 15.1 mm, |theta_p| + arccos(1 - d_n/a) = 87.35
# deg at equilibrium, 2.65 deg below the 90 deg limit of docs/model.md §9 (|theta_p| = 11.5 deg).
# Stresses: the (M5) closed forms near their singularity (1/cos^2 of the cap); stiff pads.
# Expected: radau, bdf, rosenbrock_w2 (1 ms) run to the end without a diagnosis (the ramp is slow,
# so the transient overshoot of the cap angle stays below 90 deg), T + U does not grow after
# the ramp, and the object settles on the equilibrium.
name: theta_p_near_limit
description: "Prescribed joints at 11.5 deg: cap edge 87.35 deg"
effects:
  finger_dynamics: false
  controller: none
schedule:
  ramp_s: 0.3
  motions_deg:
    - {theta_deg: [11.5, 11.5], hold_s: 0.8}
integrator:
  name: radau
  rtol: 1.0e-6
