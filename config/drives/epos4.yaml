# Drive parameter file of cia402_driver for two CiA 402 servo drives, here laid out for
# Maxon EPOS4 controllers (docs/real_gripper.md). Every value below is an EXAMPLE:
# replace each with your motor's and gearhead's data sheet and your wiring.
# Object numbers in comments are CiA 301 / CiA 402 (not vendor specific).
bus:
  interface: socketcan      # python-can interface: socketcan (can0), slcan (/dev/ttyACM0), pcan ...
  channel: can0
  bitrate: 1000000          # bit/s; must match the drives' CAN bit rate
  sync: producer            # the driver sends SYNC (0x80) every period; 'external' to follow another
  heartbeat_period_ms: 20   # written to each drive's 0x1017 (producer heartbeat time)
  heartbeat_timeout_s: 0.1  # a heartbeat older than this = drive lost -> every drive stopped
  sync_timeout_periods: 20  # external SYNC only: this many periods without SYNC = fault
  enable_timeout_s: 2.0     # bound of fault reset -> shutdown -> switch on -> enable operation
  max_lag_s: 0.1            # TPDO answers trailing the SYNCs this long = stale positions -> stop
joints:
  right_finger_joint:
    node_id: 1                      # CANopen node id (drive's DIP switches / configuration)
    gear_ratio: 84.0                # motor turns per joint turn (gearhead x any belt or linkage)
    counts_per_rev: 2048            # encoder increments per motor turn as the drive counts (4 x lines)
    torque_constant_nm_per_a: 0.0302  # k_t of the motor, N·m/A
    rated_torque_nm: 0.0302         # = 0x6076 (mN·m) on the drive; target torque 0x6071 is in ‰ of it
    direction: 1                    # +1: positive counts close the finger as the joint's +θ
    max_joint_torque_nm: 2.0        # |τ| at the joint; also written to 0x6072 (max torque, ‰)
    min_position_deg: -25.0         # inside the end stops, with the stopping distance
    max_position_deg: 30.0
    velocity_unit: rpm              # what 0x606C reports (check the drive's velocity unit)
  left_finger_joint:
    node_id: 2
    gear_ratio: 84.0
    counts_per_rev: 2048
    torque_constant_nm_per_a: 0.0302
    rated_torque_nm: 0.0302
    direction: -1                   # the left motor is mounted mirrored
    max_joint_torque_nm: 2.0
    min_position_deg: -25.0
    max_position_deg: 30.0
    velocity_unit: rpm
