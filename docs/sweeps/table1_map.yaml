# The Table I grasp map: the predicted class over both joint angles (docs/sweeps.md).
scene: table2
compute: predict
grid:
  theta1_deg: {start: -30, stop: 30, num: 40}
  theta2_deg: {start: -30, stop: 30, num: 40}
