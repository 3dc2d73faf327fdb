"""The ROS contract of the nodes, in one place: topic names, message types and QoS.

docs/interfaces.md documents each topic; the node files, the demo and the recorder take
their names and profiles from here, so that a publisher and its subscribers cannot drift
apart. The names and types are :data:`soft_gripper.io.bags.CONTRACT_TOPICS` (ROS-free:
the offline bag writer records the same topics); the profiles need rclpy.
"""

from __future__ import annotations

from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..io.bags import BEST_EFFORT_TOPICS, CONTRACT_TOPICS

__all__ = [
    'CONTRACT_TOPICS',
    'BEST_EFFORT_TOPICS',
    'JOINT_STATES',
    'COMMANDS',
    'JOINT_COMMANDS',
    'REFERENCE',
    'CONTROLLER_STATE',
    'POSE_PREDICTED',
    'POSE_SIMULATED',
    'WRENCH_RIGHT',
    'WRENCH_LEFT',
    'CLOCK',
    'DIAGNOSTICS',
    'PUBLISH_DEPTH',
    'STATE_PUBLISH_QOS',
    'STATE_SUBSCRIBE_QOS',
    'COMMAND_QOS',
    'LATEST_ONLY_QOS',
    'CLOCK_QOS',
    'MONITOR_QOS',
]

# -- topic names (types: CONTRACT_TOPICS) -------------------------------------------
JOINT_STATES = '/joint_states'
COMMANDS = '/effort_controller/commands'
JOINT_COMMANDS = '/joint_commands'
REFERENCE = '/pid_controller/reference'
CONTROLLER_STATE = '/pid_controller/controller_state'
POSE_PREDICTED = '/object_pose/predicted'
POSE_SIMULATED = '/object_pose/simulated'
WRENCH_RIGHT = '/fingertip/right/wrench'
WRENCH_LEFT = '/fingertip/left/wrench'
CLOCK = '/clock'
DIAGNOSTICS = '/diagnostics'

# -- QoS profiles ---------------------------------------------------------------------
#: Reliable with a deep writer history: a subscriber whose process was starved for a
#: while (a recorder on a busy host) is repaired from it instead of losing states
#: (with depth 10 a 0.2 s stall lost ~160 states of a 1 kHz stream).
PUBLISH_DEPTH = 1000
#: The plant's state streams (/joint_states, the simulated pose, the wrenches), published.
STATE_PUBLISH_QOS = QoSProfile(depth=PUBLISH_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
#: /joint_states as the controller takes it: each state is answered at once, so a short
#: queue suffices.
STATE_SUBSCRIBE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: Commands and references: only the latest matters, and it must arrive.
COMMAND_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
#: A subscriber that works on the newest sample only (pose_predictor's joint states).
LATEST_ONLY_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
#: /clock: best effort, as Gazebo and rosbag2 publish it.
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
#: A monitor that must see every sample of a 1 kHz stream although it spins in bursts
#: (the demo's summary).
MONITOR_QOS = QoSProfile(
    depth=5000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST
)
