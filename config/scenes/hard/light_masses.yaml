# HARD CASE (stiffness): finger inertia, object mass and object inertia / 100.
# Stresses: every eigenvalue scaled by 1/mass: -K_D/I_f -> -1.1e7 1/s, object contact modes
# 10x faster; the mass matrix's diagonal spans 3e-3 kg to 1.25e-6 kg*m^2.
# Expected: radau, bdf run to the end and settle on the equilibrium (gravity is 100x weaker
# relative to the pad, so the object hardly sags); rk4 at 1e-5 s is refused at t = 0 (limit
# 2.2e-7 s, eigenvalue -1.28e7 1/s).
name: light_masses
description: "PID grasp to 6 deg with I_f, m, I_obj / 100"
gripper:
  m: 0.003          # kg
  I_obj: 1.25e-6    # kg*m^2
  I_f: 1.25e-6      # kg*m^2
schedule:
  hold_s: 0.5
  motions_deg:
    - [6, 6]
integrator:
  name: radau
  rtol: 1.0e-6
