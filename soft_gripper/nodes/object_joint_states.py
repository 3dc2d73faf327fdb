"""``object_joint_states``: the simulated object pose as joint states, for the robot model.

The URDF (``soft_gripper.description``) gives the object three unactuated
joints, x, y (prismatic) and θ (continuous) in ``gripper_base``. This node
subscribes ``/object_pose/simulated`` (``geometry_msgs/PoseStamped``, frame
``gripper_base``) and publishes each pose as a ``sensor_msgs/JointState`` of
those joints, ``position = [x, y, θ]`` (m, m, rad) with the pose's stamp, on
``/object_joint_states``; a second ``robot_state_publisher`` (in
``sim.launch.py``) turns it into the ``object`` frame, so that RViz draws the
URDF's object where the simulator has it. ``/joint_states`` stays the
contract's, with the fingers only.

A pose in another frame, or with a non-finite value, is dropped with a
(throttled) reason. To show the predicted pose instead, remap
``/object_pose/simulated:=/object_pose/predicted``.
"""

from __future__ import annotations

from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState

from ..description import FRAME_ID, OBJECT_JOINT_NAMES
from . import messages as m
from .node_support import ParamSpec, Throttle, declare, run

SPECS = (
    ParamSpec(
        'joint_names',
        list(OBJECT_JOINT_NAMES),
        "The object's x, y and theta joints of the URDF",
        read_only=True,
    ),
    ParamSpec('frame_id', FRAME_ID, 'Frame the poses must be in (the URDF root)', read_only=True),
)


class ObjectJointStates(Node):
    """The relay node; see the module docstring."""

    def __init__(self, **kwargs):
        super().__init__('object_joint_states', **kwargs)
        p = declare(self, SPECS)
        self.joint_names = [str(n) for n in p['joint_names']]
        if len(self.joint_names) != 3:
            raise ValueError(f'joint_names = {self.joint_names!r}: need three names (x, y, theta)')
        self.frame_id = p['frame_id']
        self._log = Throttle(1.0)
        self._pub = self.create_publisher(JointState, '/object_joint_states', 10)
        self.create_subscription(PoseStamped, '/object_pose/simulated', self._on_pose, 100)
        self.get_logger().info(f'object_joint_states: {self.joint_names} in {self.frame_id!r}')

    def _on_pose(self, msg: PoseStamped) -> None:
        if msg.header.frame_id != self.frame_id:
            self._log(
                self.get_logger().warn,
                'frame',
                f'dropped a pose in frame {msg.header.frame_id!r}: need {self.frame_id!r}',
            )
            return
        try:
            pose = m.pose_from_msg(msg)
        except ValueError as exc:
            self._log(self.get_logger().warn, 'bad-input', f'dropped a pose: {exc}')
            return
        self._pub.publish(m.arrays_to_joint_state(msg.header.stamp, self.joint_names, pose))


def main(args=None) -> int:
    """Console script ``object_joint_states``."""
    return run(ObjectJointStates, args=args)


if __name__ == '__main__':
    raise SystemExit(main())
