# gripper_sim defaults: the Table II scene's physics (config/scenes/table2.yaml).
# ros2 run soft_gripper gripper_sim --ros-args --params-file config/gripper.yaml
gripper_sim:
  ros__parameters:
    scene: table2                  # config/scenes/<name>.yaml or a path
    initial_state: grasp           # grasp (held at initial_grasp_deg) | scene (the scene's own)
    initial_grasp_deg: [6.0, 6.0]  # joint angles of the held start, deg
    pacing: synchronous            # synchronous | lockstep | free_run (docs/interfaces.md)
    real_time_factor: 1.0          # synchronous: simulated s per wall s (0: as fast as possible)
    transport_delay_periods: 0     # synchronous/lockstep: torques applied this many periods late
    state_rate_hz: 1000.0          # Hz; one /joint_states per period
    actuator_inertia: 0.05         # kg*m^2 added to each finger (see gripper_sim docstring)
    integrator: rosenbrock_w2
    frame_id: gripper_base
    joint_names: [right_finger_joint, left_finger_joint]
    torque_timeout_s: 0.1          # free_run: stale torques -> hold zero torque
    answer_timeout_s: 1.0          # synchronous/lockstep: report an unanswered state after this
    on_answer_timeout: wait        # wait | zero_torque
    max_abs_torque: 500.0          # N*m; larger commands are clamped to it (with a warning)
    controller_reset_service: /pid_controller/reset   # called by ~/reset ('' for none)
    wrench_rate_hz: 100.0          # of simulated time
    marker_rate_hz: 30.0           # of simulated time
    diagnostics_period_s: 1.0
