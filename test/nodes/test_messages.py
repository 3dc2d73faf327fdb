"""soft_gripper.nodes.messages: conversions and validation (no processes)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from deps import require  # noqa: E402

require('rclpy')

from builtin_interfaces.msg import Time as TimeMsg  # noqa: E402
from hypothesis import given  # noqa: E402
from hypothesis import strategies as st
from rclpy.time import Time  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from soft_gripper.nodes import messages as m  # noqa: E402

JOINTS = ['right_finger_joint', 'left_finger_joint']


def test_joint_state_round_trip_and_name_matching():
    msg = m.arrays_to_joint_state(1.5, JOINTS, [0.1, 0.2], [1.0, 2.0], [0.01, 0.02])
    assert msg.header.stamp == TimeMsg(sec=1, nanosec=500_000_000)
    q, qd, u = m.joint_state_to_arrays(msg, JOINTS)
    np.testing.assert_array_equal(q, [0.1, 0.2])
    np.testing.assert_array_equal(qd, [1.0, 2.0])
    np.testing.assert_array_equal(u, [0.01, 0.02])
    # reversed order in the message, plus an extra joint: matched by name
    rev = JointState(
        name=['extra', JOINTS[1], JOINTS[0]],
        position=[9.0, 0.2, 0.1],
        velocity=[9.0, 2.0, 1.0],
        effort=[9.0, 0.02, 0.01],
    )
    q2, qd2, u2 = m.joint_state_to_arrays(rev, JOINTS)
    np.testing.assert_array_equal(q2, q)
    np.testing.assert_array_equal(qd2, qd)
    np.testing.assert_array_equal(u2, u)


def test_joint_state_errors_name_the_problem():
    with pytest.raises(ValueError, match='left_finger_joint'):
        m.joint_state_to_arrays(
            JointState(name=[JOINTS[0]], position=[0.0], velocity=[0.0], effort=[0.0]), JOINTS
        )
    bad = JointState(
        name=JOINTS, position=[0.0, float('nan')], velocity=[0.0, 0.0], effort=[0.0, 0.0]
    )
    with pytest.raises(ValueError, match=r"non-finite position nan for joint 'left_finger_joint'"):
        m.joint_state_to_arrays(bad, JOINTS)
    short = JointState(name=JOINTS, position=[0.0], velocity=[0.0, 0.0], effort=[0.0, 0.0])
    with pytest.raises(ValueError, match="'position' has 1 values for 2 names"):
        m.joint_state_to_arrays(short, JOINTS)
    with pytest.raises(ValueError, match='more than once'):
        m.joint_state_to_arrays(JointState(name=[JOINTS[0]] * 2, position=[0.0, 0.0]), JOINTS)
    positions_only = JointState(name=JOINTS, position=[0.3, 0.4])
    with pytest.raises(ValueError, match="'velocity' is empty"):
        m.joint_state_to_arrays(positions_only, JOINTS)
    q, qd, u = m.joint_state_to_arrays(positions_only, JOINTS, require=('position',))
    np.testing.assert_array_equal(q, [0.3, 0.4])
    assert np.isnan(qd).all() and np.isnan(u).all()


def test_float64_array_validation():
    arr = m.float64_array(m.make_float64_multiarray([0.5, -0.5]), 2, '/effort_controller/commands')
    np.testing.assert_array_equal(arr, [0.5, -0.5])
    with pytest.raises(ValueError, match=r'/pid_controller/reference: expected 2 values, got 3'):
        m.float64_array(Float64MultiArray(data=[1.0, 2.0, 3.0]), 2, '/pid_controller/reference')
    with pytest.raises(
        ValueError, match=r'/effort_controller/commands: non-finite value inf at index 1'
    ):
        m.float64_array(
            Float64MultiArray(data=[1.0, float('inf')]), 2, '/effort_controller/commands'
        )
    assert m.float64_array(Float64MultiArray(data=[1.0, 2.0, 3.0]), None, 't').shape == (3,)


def test_multiarray_layout():
    msg = m.make_float64_multiarray(np.arange(8.0).reshape(2, 4), [('joint', 2), ('field', 4)])
    assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == [
        ('joint', 2, 8),
        ('field', 4, 4),
    ]
    with pytest.raises(ValueError, match='layout'):
        m.make_float64_multiarray([1.0, 2.0], [('joint', 3)])


@given(x=st.floats(-1, 1), y=st.floats(-1, 1), theta=st.floats(-math.pi + 1e-9, math.pi))
def test_planar_pose_round_trip(x, y, theta):
    msg = m.pose_stamped(0.0, 'gripper_base', x, y, theta)
    assert msg.header.frame_id == 'gripper_base'
    q = msg.pose.orientation
    assert q.x == 0.0 and q.y == 0.0 and math.isclose(q.z**2 + q.w**2, 1.0)
    x2, y2, th2 = m.pose_from_msg(msg)
    assert (x2, y2) == (x, y)
    assert math.isclose(math.remainder(th2 - theta, 2 * math.pi), 0.0, abs_tol=1e-12)
    assert m.pose_from_msg(msg.pose)[2] == th2


def test_pose_rejects_non_finite():
    with pytest.raises(ValueError, match='pose.theta'):
        m.pose_stamped(0.0, 'gripper_base', 0.0, 0.0, float('nan'))


def test_wrench():
    w = m.wrench_stamped(2.0, 'gripper_base', 1.0, -2.0, 0.5)
    assert (w.wrench.force.x, w.wrench.force.y, w.wrench.force.z) == (1.0, -2.0, 0.0)
    assert (w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z) == (0.0, 0.0, 0.5)
    assert w.header.stamp.sec == 2


@given(st.floats(0.0, 1e6))
def test_time_round_trips(seconds):
    msg = m.seconds_to_time_msg(seconds)
    assert 0 <= msg.nanosec < 1_000_000_000
    assert abs(m.time_to_seconds(msg) - seconds) <= 1e-9 * (1 + seconds * 1e-6)
    t = m.seconds_to_time(seconds)
    assert isinstance(t, Time)
    assert m.to_time_msg(t) == msg
    assert m.clock_msg(seconds).clock == msg


def test_time_edge_cases():
    assert m.seconds_to_time_msg(-0.25) == TimeMsg(sec=-1, nanosec=750_000_000)
    assert m.seconds_to_time_msg(0.9999999999) == TimeMsg(sec=1, nanosec=0)
    with pytest.raises(ValueError):
        m.seconds_to_time_msg(float('nan'))
    with pytest.raises(ValueError):
        m.seconds_to_time(-1.0)
    with pytest.raises(TypeError):
        m.time_to_seconds('1.0')


def test_joint_command_efforts_by_name_and_errors_name_the_topic():
    msg = JointState(name=[JOINTS[1], JOINTS[0]], effort=[0.2, 0.4])
    np.testing.assert_array_equal(m.joint_command_efforts(msg, JOINTS), [0.4, 0.2])
    with pytest.raises(ValueError, match='/joint_commands') as e:
        m.joint_command_efforts(JointState(name=['elbow', 'wrist'], effort=[1.0, 1.0]), JOINTS)
    assert '/joint_states' not in str(e.value)
