# HARD CASE (model leaves validity): the fingers open and the contact is lost.
# Prescribed joints ramp 0 -> 3 deg, then (minimum-jerk, 0.1 s) to -1 deg: d_n passes through
# zero and below -delta_c = 1e-6 m while the joints open.
# Expected: every integrator stops with the diagnosis quantity "dn" (contact lost) at the same
# time within its tolerance (the time is set by the prescribed kinematics, ~0.26 s); which
# fingertip is named depends on which tip's d_n crosses first (symmetric: "right" is checked
# first).
name: contact_opens
description: "Prescribed joints 3 -> -1 deg: contact lost"
effects:
  finger_dynamics: false
  controller: none
schedule:
  ramp_s: 0.1
  motions_deg:
    - {theta_deg: [3, 3], hold_s: 0.2}
    - {theta_deg: [-1, -1], hold_s: 0.2}
integrator:
  name: radau
  rtol: 1.0e-6
