# The paper's Table II (Inoue & Hirai, Fig. 14): PID to eight set-points, 1.0 s each,
# from the undeformed contact of Fig. 9(a).  Parameters: Table I (docs/model.md §1).
# This scene's physics is the default of the simulator and the predictor.
name: table2
description: "Table II sequence of motions under the paper's PID (Fig. 14)"
gripper:
  a: 0.020          # m
  E: 2.32e+5        # Pa
  c_n: 300.0        # N*s/m
  c_t: 300.0        # N*s/m
  L: 0.0762         # m
  d_fi: 0.004       # m
  W_fi: 0.0485      # m
  W_obj: 0.049      # m
  m: 0.3            # kg
  I_obj: 125.0e-6   # kg*m^2
  I_f: 125.0e-6     # kg*m^2
  alpha: 20000.0    # 1/s
  beta: 10000.0     # 1/s
  g: 9.81           # m/s^2
pid:
  p: 300.0          # N*m/rad
  d: 14.0           # N*m*s/rad
  i: 0.1            # N*m/(rad*s)
effects:
  gravity: true
  tangential_deformation: true
  viscosity: true
  finger_dynamics: true
  controller: pid
  external_force: false
  fingertip_model: parallel
  tangential_coupling: corrected
  rolling_stabilisation: velocity
joint_limits_deg: [-30.0, 30.0]
initial_state:
  x: 0.0
  y: 0.0762
  theta_deg: 0.0
  theta1_deg: 0.0
  theta2_deg: 0.0
schedule:
  hold_s: 1.0
  motions_deg:
    - [6, 6]
    - [20, -10]
    - [-2, 13]
    - [-10, 20]
    - [-7, 17]
    - [17, -7]
    - [-15, 25]
    - [5, 5]
integrator:
  # compiled Rodas4 (analytic Jacobian, dense output): ~20 ms for the 8 s scene, within
  # 1e-7 rad / 1e-8 m of the reference along the whole trajectory (docs/accuracy.md)
  name: rodas4
  rtol: 1.0e-4
output:
  sample_rate_hz: 1000.0
