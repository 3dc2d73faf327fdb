# Drive parameter file of the emulated gripper (tools/cia402_emulator.py), used by the tests
# and by `cia402_driver` run against the emulator. Same layout as epos4.yaml (documented there).
# The left finger's motor is mounted mirrored (direction -1) and the two joints have
# different gears, so that a mix-up of joints, signs or scales shows in the tests.
bus:
  interface: slcan          # the emulator is an SLCAN adapter on a pseudo-terminal
  channel: /dev/null        # replaced by the pty path the emulator prints (can_channel)
  bitrate: 1000000
  sync: producer
  heartbeat_period_ms: 20
  heartbeat_timeout_s: 0.5
  enable_timeout_s: 2.0
  # The emulated drives are a Python process on the host that runs the driver, the
  # controller and the tests: when that host is starved, their answers trail the SYNCs for
  # the host's sake, not the bus's. A real bus keeps epos4.yaml's 0.1 s; the tests that
  # provoke and time a lag set it back to 0.1 s themselves (test/drives/test_cia402.py).
  max_lag_s: 0.5
joints:
  right_finger_joint:
    node_id: 1
    gear_ratio: 100.0
    counts_per_rev: 4096
    torque_constant_nm_per_a: 0.0302
    rated_torque_nm: 0.2
    direction: 1
    max_joint_torque_nm: 60.0
    min_position_deg: -40.0
    max_position_deg: 40.0
    velocity_unit: rpm
  left_finger_joint:
    node_id: 2
    gear_ratio: 84.0
    counts_per_rev: 2048
    torque_constant_nm_per_a: 0.0302
    rated_torque_nm: 0.2
    direction: -1
    max_joint_torque_nm: 60.0
    min_position_deg: -40.0
    max_position_deg: 40.0
    velocity_unit: increments_per_s
