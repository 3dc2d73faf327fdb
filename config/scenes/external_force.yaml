# Fig. 12/13 of the paper: the joints are held fixed (prescribed, no controller),
# an external force rotates the pinched object, and after the force is relaxed the
# object returns to its orientation.  Parameters: Table I defaults.
name: external_force
description: "Fixed joints at 6 deg; a 2 N push at the object's top edge for 0.5 s, then released"
effects:
  finger_dynamics: false     # joint angles prescribed: ramp 0 -> 6 deg in 0.3 s, then fixed
  controller: none
  external_force: true
schedule:
  ramp_s: 0.3
  motions_deg:
    - {theta_deg: [6, 6], hold_s: 3.0}
external_force:
  # leftward force at 30 mm above the centre (object frame): a counter-clockwise torque
  - {t_start_s: 1.0, t_end_s: 1.5, force_N: [-2.0, 0.0], point_m: [0.0, 0.03]}
integrator:
  name: radau
  rtol: 1.0e-7
