# HARD CASE (violent input): desired angles alternating every 10 ms.
# After a 0.2 s grasp at (6, 6) deg the set-point jumps between (8, 4) and (4, 8) deg every
# 10 ms for 0.1 s: 10 torque steps of K_P * 0.07 rad = 21 N*m, each a new constant-input
# segment (adaptive methods restart, rk4 re-checks its stability limit at each).
# Expected: radau, bdf, rosenbrock_w2 (1 ms) run to the end with bounded residuals; the object is
# shaken but stays grasped (no diagnosis); rk4 at 5e-5 s is refused at t = 0
# (limit 2.18e-5 s); at 1e-5 s it is checked again, and allowed, at each of the 11 segments.
name: alternating_setpoints
description: "PID set-point alternating (8,4) <-> (4,8) deg every 10 ms"
schedule:
  motions_deg:
    - {theta_deg: [6, 6], hold_s: 0.2}
    - {theta_deg: [8, 4], hold_s: 0.01}
    - {theta_deg: [4, 8], hold_s: 0.01}
    - {theta_deg: [8, 4], hold_s: 0.01}
    - {theta_deg: [4, 8], hold_s: 0.01}
    - {theta_deg: [8, 4], hold_s: 0.01}
    - {theta_deg: [4, 8], hold_s: 0.01}
    - {theta_deg: [8, 4], hold_s: 0.01}
    - {theta_deg: [4, 8], hold_s: 0.01}
    - {theta_deg: [8, 4], hold_s: 0.01}
    - {theta_deg: [4, 8], hold_s: 0.01}
integrator:
  name: radau
  rtol: 1.0e-6
