# HARD CASE (long horizon): 60 s of simulated time holding the PID grasp at (6, 6) deg.
# Stresses: slow drift — the velocity-level rolling stabilisation lets R1, R2 of (M4') drift
# (docs/model.md M14), the PID integral keeps winding slowly (K_I = 0.1), round-off accumulates.
# Expected: the fastest suitable integrator (see test_hard_cases.py) runs to the end; the
# holonomic residual stays bounded, the rolling drift grows at most linearly, and the pose at
# 60 s is the equilibrium at the reached joint angles.
name: long_hold_60s
description: "PID grasp at (6, 6) deg held for 60 s"
schedule:
  motions_deg:
    - {theta_deg: [6, 6], hold_s: 60.0}
integrator:
  name: radau
  rtol: 1.0e-6
