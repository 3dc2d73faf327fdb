# HARD CASE (stiffness): Baumgarte gains alpha and beta x10 (2e5, 1e5 1/s).
# Stresses: the constraint-stabilisation eigenvalues move from ~-2e4 to ~-2e5 1/s (double -alpha,
# -beta), ten times stiffer than the default; the PID grasp of Table II motion 1.
# Expected: radau, bdf and rosenbrock_w2 (1 ms, L-stable) run to the end with the same settled pose as
# the default gains (the gains change how fast violations relax, not the equilibrium);
# rk4: limit 1.39e-5 s (eigenvalue -2e5 1/s), so 1e-5 s runs and 2e-5 s is refused at t = 0
# (quantity "step_size").
name: baumgarte_x10
description: "PID grasp to 6 deg with alpha, beta x10"
gripper:
  alpha: 200000.0   # 1/s
  beta: 100000.0    # 1/s
schedule:
  hold_s: 0.5
  motions_deg:
    - [6, 6]
integrator:
  name: radau
  rtol: 1.0e-6
