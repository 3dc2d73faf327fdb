"""``object_joint_states``: the simulated object pose as the URDF's object joints, over DDS."""

from __future__ import annotations

import math

import pytest
from node_helpers import deep_qos

pytestmark = pytest.mark.ros

OBJECT_JOINTS = ['object_x_joint', 'object_y_joint', 'object_theta_joint']


def _pose(frame: str, x: float, y: float, theta: float, sec: int):
    from geometry_msgs.msg import PoseStamped

    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.header.stamp.sec = sec
    msg.pose.position.x, msg.pose.position.y = x, y
    # a rotation by theta about z, written out here (not through the package's messages)
    msg.pose.orientation.z, msg.pose.orientation.w = math.sin(theta / 2), math.cos(theta / 2)
    return msg


def test_poses_become_object_joint_states_and_other_frames_are_dropped(ros_processes, ros_node):
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState

    relay = ros_processes.start('object_joint_states')
    ros_processes.wait_for_log(relay, r'\]: object_joint_states: ')
    got = ros_node.subscribe('/object_joint_states', JointState, deep_qos())
    pub = ros_node.publisher('/object_pose/simulated', PoseStamped)
    ros_node.wait_for_subscribers(pub, 1, timeout=30)
    ros_node.wait_for_publishers('/object_joint_states', 1, timeout=30)

    pub.publish(_pose('world', 1.0, 2.0, 0.5, sec=1))  # not the URDF's root: dropped
    ros_processes.wait_for_log(relay, r"dropped a pose in frame 'world'", timeout=30)
    poses = [(0.003, 0.0762, 0.2), (-0.01, 0.07, -2.5), (0.0, 0.08, 3.0)]
    for k, (x, y, th) in enumerate(poses, start=2):
        pub.publish(_pose('gripper_base', x, y, th, sec=k))
    ros_node.wait_for(
        lambda: len(got) >= len(poses), timeout=30, what='one joint state per pose in gripper_base'
    )
    ros_node.spin_for(0.3)
    assert len(got) == len(poses)
    for msg, (k, pose) in zip(got, enumerate(poses, start=2)):
        assert list(msg.name) == OBJECT_JOINTS
        assert msg.header.stamp.sec == k
        assert list(msg.position) == pytest.approx(pose, abs=1e-12)
