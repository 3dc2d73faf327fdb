# HARD CASE (violent input): an external force of 10x the object's weight (29.43 N, downward)
# for 5 ms, applied 10 mm off-centre, while the PID holds a grasp at (6, 6) deg.
# Stresses: two input discontinuities 5 ms apart; the impulse 0.147 N*s gives the 0.3 kg
# object ~0.5 m/s in 5 ms, absorbed by the pads' viscosity and stiffness.
# Expected: radau, bdf, rosenbrock_w2 (1 ms) run to the end, the grasp survives (no diagnosis) and
# settles back to the equilibrium pose at the reached joint angles (no rolling drift beyond
# the velocity-level Baumgarte's).
name: force_impulse
description: "PID grasp at 6 deg; 29.43 N down for 5 ms at 10 mm off-centre"
effects:
  external_force: true
schedule:
  hold_s: 0.6
  motions_deg:
    - [6, 6]
external_force:
  - {t_start_s: 0.3, t_end_s: 0.305, force_N: [0.0, -29.43], point_m: [0.01, 0.0]}
integrator:
  name: radau
  rtol: 1.0e-6
