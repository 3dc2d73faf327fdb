# Table II of the paper: desired joint angles (deg), each held hold_s seconds.
name: table2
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
