# pid_controller defaults: the paper's gains (Inoue & Hirai, Table I; docs/model.md M15).
# ros2 run soft_gripper pid_controller --ros-args --params-file config/controller.yaml
# u_clamp 500 N*m = gripper_sim's max_abs_torque: the PID saturates (with anti-windup) first.
pid_controller:
  ros__parameters:
    joint_names: [right_finger_joint, left_finger_joint]
    gains:
      right_finger_joint: {p: 300.0, i: 0.1, d: 14.0, u_clamp: 500.0, i_clamp: .inf, antiwindup: true}
      left_finger_joint:  {p: 300.0, i: 0.1, d: 14.0, u_clamp: 500.0, i_clamp: .inf, antiwindup: true}
    limits:                        # references outside [min, max] rad are refused (±30 deg)
      right_finger_joint: {min_position: -0.5235987755982988, max_position: 0.5235987755982988}
      left_finger_joint:  {min_position: -0.5235987755982988, max_position: 0.5235987755982988}
    wait_for_reference: true
    joint_state_timeout_s: 0.5     # wall time; stale joint states -> stop commanding
    max_dt_s: 0.05
    nominal_dt_s: 0.001
    controller_state_decimation: 10   # 100 Hz of a 1 kHz loop
