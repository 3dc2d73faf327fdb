# HARD CASE (degenerate geometry): deformation approaching zero, contact about to open.
# Prescribed joints ramp 0 -> 6 deg and back to 0.05 deg, gravity off: d_n -> 66 um, where
# the pads' normal stiffness 2 pi E d_n is ~100 N/m (vs 1.2e4 N/m at 6 deg) and the contact
# is 66 um from opening.  (With gravity on, the symmetric grasp stops being a minimum below
# ~0.7 deg: the object slides out, see contact_opens.yaml for the validity exit.)
# Expected: radau, bdf run to the end with bounded residuals; T + U does not grow once the
# joints are fixed.  The object does NOT settle within 0.7 s: the pads' tangential stiffness
# (~96 N/m each at 66 um) against c_t relaxes its height with a ~3 s time constant, so it
# still creeps toward the equilibrium of (0.05, 0.05) deg (0.19 mm away at 0.7 s).
name: contact_about_to_open
description: "Prescribed joints 6 -> 0.05 deg, no gravity: d_n -> 66 um"
effects:
  gravity: false
  finger_dynamics: false
  controller: none
schedule:
  ramp_s: 0.1
  motions_deg:
    - {theta_deg: [6, 6], hold_s: 0.2}
    - {theta_deg: [0.05, 0.05], hold_s: 0.5}
integrator:
  name: radau
  rtol: 1.0e-6
