# HARD CASE (stiffness): K_P x10 with K_D x sqrt(10).
# The finger mode I_f th'' + K_D th' + K_P th = 0 has damping ratio K_D / (2 sqrt(K_P I_f));
# scaling K_D by sqrt(10) keeps it at 36.1 (heavily overdamped: poles -K_D/I_f and -K_P/K_D),
# while the fast pole -K_D/I_f moves from -1.1e5 to -3.5e5 1/s (K_D: 14 -> 44.27).
# Stresses: the stiffest finger mode; the proportional offset drops ~10x.
# Expected: radau, bdf, rosenbrock_w2 (1 ms) run to the end; the settled pose is the equilibrium at
# the reached joint angles; rk4 at 1e-5 s is refused at t = 0 (quantity "step_size", limit
# 7.5e-6 s, eigenvalue -3.7e5 1/s).  rosenbrock_w2 at 1 ms is NOT suitable: it is stable but so
# inaccurate on the -K_P/K_D mode that it leaves validity (cap edge) at ~9 ms.
name: kp_x10
description: "PID grasp to 6 deg with p = 3000, d = 44.27 (x sqrt 10)"
pid:
  p: 3000.0         # N*m/rad
  d: 44.27          # N*m*s/rad  (14 * sqrt(10))
  i: 0.1            # N*m/(rad*s)
schedule:
  hold_s: 0.5
  motions_deg:
    - [6, 6]
integrator:
  name: radau
  rtol: 1.0e-6
