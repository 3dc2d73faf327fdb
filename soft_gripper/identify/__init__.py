"""Identification: fit the model's parameters to recorded grasps (ROS-free).

bag → :mod:`soft_gripper.io.series` (recorded channels) → experiments
(:mod:`.static`: settled windows against the equilibrium and its holding
torques; :mod:`.replay`: the recorded run replayed through the scene) →
:func:`.estimate.fit` (weighted least squares, intervals, correlations,
identifiability) → a fitted scene YAML (:mod:`.api`).  Imports core and io,
never nodes or rclpy (``test/test_core_is_ros_free.py``).
"""
