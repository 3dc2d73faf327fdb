# gripper_sim defaults: the Table II scene's physics (config/scenes/table2.yaml).
# ros2 run soft_gripper gripper_sim --ros-args --params-file config/gripper.yaml
gripper_sim:
  ros__parameters:
    scene: table2                  # config/scenes/<name>.yaml or a path
    pacing: realtime               # realtime | lockstep
    state_rate_hz: 1000.0          # Hz; one /joint_states per period
    actuator_inertia: 0.05         # kg*m^2 added to each finger (see gripper_sim docstring)
    integrator: rosenbrock_w2
    frame_id: gripper_base
    joint_names: [right_finger_joint, left_finger_joint]
    torque_timeout_s: 0.1          # realtime: stale torques -> hold zero torque
    lockstep_timeout_s: 1.0        # lockstep: report an unanswered state after this
    lockstep_on_timeout: wait      # wait | zero_torque
    max_abs_torque: 500.0          # N*m; larger commands are dropped
    wrench_rate_hz: 100.0          # of simulated time
    marker_rate_hz: 30.0           # of simulated time
    diagnostics_period_s: 1.0
