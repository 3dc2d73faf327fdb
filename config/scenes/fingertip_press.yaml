# Fig. 7: one fingertip pressed on a plane at displacement d and relative angle theta_p;
# the force of the parallel model (pi E d^2 / cos theta_p) and of the radial one (pi E d^2).
name: fingertip_press
kind: fingertip_press
press:
  d_m: [0.002, 0.004, 0.006, 0.0075]
  theta_p_deg: [-40, -35, -30, -25, -20, -15, -10, -5, 0, 5, 10, 15, 20, 25, 30, 35, 40]
