# HARD CASE (stiffness): Baumgarte gains alpha and beta x100 (2e6, 1e6 1/s).
# Stresses: constraint eigenvalues near -2e6 1/s; stiffness ratio ~1e8 against the 0.05 s
# object motion.  Implicit methods must not notice beyond a few more Newton iterations.
# Expected: radau, bdf, rosenbrock_w2 (1 ms) run to the end, same settled pose as the default gains;
# rk4 at 1e-5 s is refused at t = 0 (quantity "step_size", limit 1.39e-6 s, eigenvalue -2e6 1/s).
name: baumgarte_x100
description: "PID grasp to 6 deg with alpha, beta x100"
gripper:
  alpha: 2000000.0  # 1/s
  beta: 1000000.0   # 1/s
schedule:
  hold_s: 0.5
  motions_deg:
    - [6, 6]
integrator:
  name: radau
  rtol: 1.0e-6
