# HARD CASE (stiffness): E x100 (2.32e7 Pa, a hard rubber).
# Stresses: the pad's normal stiffness 2 pi E d_n grows 100x, so the object's contact modes
# become fast (~1e3-1e4 rad/s) and the PID holds the fingers short of the set-point (the pad
# pushes back 100x harder per metre of deformation).
# Expected: radau, bdf, rosenbrock_w2 (1 ms) run to the end and settle on the equilibrium at the
# reached joint angles; rk4 limit 2.18e-5 s (the finger mode -K_D/I_f still sets it), so
# rk4 at 5e-5 s is refused with the step-size diagnosis.
name: hard_rubber
description: "PID grasp to 6 deg with E = 2.32e7 Pa"
gripper:
  E: 2.32e+7        # Pa
schedule:
  hold_s: 0.5
  motions_deg:
    - [6, 6]
integrator:
  name: radau
  rtol: 1.0e-6
