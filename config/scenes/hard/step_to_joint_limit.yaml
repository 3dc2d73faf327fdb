# HARD CASE (violent input): PID set-point step from 0 deg to the joint limit (30, 30 deg).
# Stresses: a torque step of K_P * 0.52 rad = 157 N*m on each finger; the fingers drive into
# the pad far beyond any equilibrium (no equilibrium exists above ~12 deg: the cap edge
# reaches 90 deg).
# Expected: the model leaves its validity within a few ms: every integrator stops with the
# same diagnosis (quantity cap_edge_angle, both fingertips symmetric; the right one is
# checked first) at the same time within its tolerance.
name: step_to_joint_limit
description: "PID step 0 -> 30 deg (joint limit) on both fingers"
schedule:
  hold_s: 0.1
  motions_deg:
    - [30, 30]
integrator:
  name: radau
  rtol: 1.0e-6
