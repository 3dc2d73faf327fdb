"""pid_controller alone, with the test node as its hardware: bad input, watchdog, parameters."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from node_helpers import JOINTS, deep_qos, get_parameters, reference_msg, set_parameters

pytestmark = pytest.mark.ros

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'controller.yaml'


class FakeHardware:
    """Publishes joint states from the test node and collects the PID's answers."""

    def __init__(self, ros_node):
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
        self.ros_node = ros_node
        self.JointState = JointState
        self.cmds = ros_node.subscribe('/effort_controller/commands', Float64MultiArray,
                                       deep_qos())
        self.js = ros_node.publisher('/joint_states', JointState)
        self.ref = ros_node.publisher('/pid_controller/reference', Float64MultiArray)
        self.t = 0.0
        ros_node.wait_for_subscribers(self.js, 1)
        ros_node.wait_for_subscribers(self.ref, 1)

    def state(self, position=(0.0, 0.0), velocity=(0.0, 0.0), stamp=None):
        msg = self.JointState(name=JOINTS, position=list(position), velocity=list(velocity),
                              effort=[0.0, 0.0])
        self.t = self.t + 0.001 if stamp is None else stamp
        msg.header.stamp.sec = int(self.t)
        msg.header.stamp.nanosec = int(round((self.t % 1.0) * 1e9))
        return msg

    def exchange(self, msg=None, timeout=10.0):
        """Publish one joint state; return the command that answers it."""
        n = len(self.cmds)
        self.js.publish(msg if msg is not None else self.state())
        self.ros_node.wait_for(lambda: len(self.cmds) > n, timeout, what='a command')
        return list(self.cmds[-1].data)

    def set_reference(self, rad, expect):
        """Publish a reference until a command shows it took effect."""
        for _ in range(50):
            self.ref.publish(reference_msg(*rad))
            self.ros_node.spin_for(0.05)
            u = self.exchange()
            if all(abs(a - b) < 0.05 * abs(b) + 1e-3 for a, b in zip(u, expect)):
                return u
        raise AssertionError(f'reference {rad} never took effect (last command {u})')


def _close(u, expect, rel=1e-3):
    return all(math.isclose(a, b, rel_tol=rel, abs_tol=1e-6) for a, b in zip(u, expect))


def test_bad_references_and_states_are_dropped_and_named(ros_processes, ros_node):
    pid = ros_processes.start('pid_controller')
    ros_processes.wait_for_log(pid, r'pid_controller: joints')
    hw = FakeHardware(ros_node)
    # e = 0 - 0.1 rad: u = -K_P e = +30 N·m on the right joint, -30 on the left
    hw.set_reference([0.1, -0.1], expect=[30.0, -30.0])
    for bad, logged in [([math.nan, 0.1], 'non-finite value nan at index 0'),
                        ([0.1, math.inf], 'non-finite value inf at index 1'),
                        ([0.1], 'expected 2 values, got 1'),
                        ([1.0, 0.0], '1.0 rad for right_finger_joint is outside')]:
        hw.ref.publish(reference_msg(*bad))
        ros_processes.wait_for_log(pid, re.escape(logged), timeout=10)
        u = hw.exchange()
        assert _close(u, [30.0, -30.0]), (bad, u)
    # a bad joint state is dropped (no answer) with its value named; the next one answers
    n = len(hw.cmds)
    hw.js.publish(hw.state(position=(math.nan, 0.0)))
    ros_processes.wait_for_log(pid, r"dropped a joint state: .*non-finite position nan "
                                    r"for joint 'right_finger_joint'", timeout=10)
    assert len(hw.cmds) == n
    assert _close(hw.exchange(), [30.0, -30.0])
    # every joint state is answered exactly once (lockstep relies on it), a repeated
    # stamp (a state offered again) with the same command and no second integration
    n = len(hw.cmds)
    for _ in range(5):
        hw.js.publish(hw.state())
    again = hw.state(stamp=hw.t)
    hw.js.publish(again)
    ros_node.wait_for(lambda: len(hw.cmds) >= n + 6, what='six answers')
    ros_node.spin_for(0.3)
    assert len(hw.cmds) == n + 6
    assert list(hw.cmds[-1].data) == list(hw.cmds[-2].data)
    assert pid.running()


def test_stale_joint_states_stop_the_controller(ros_processes, ros_node):
    pid = ros_processes.start('pid_controller', '--ros-args', '-p', 'joint_state_timeout_s:=0.3')
    ros_processes.wait_for_log(pid, r'pid_controller: joints')
    hw = FakeHardware(ros_node)
    hw.set_reference([0.05, 0.05], expect=[15.0, 15.0])
    for _ in range(20):
        hw.exchange()
    ros_processes.wait_for_log(pid, r'no valid /joint_states for 0\.\d+ s '
                                    r'\(joint_state_timeout_s = 0\.3 s\): stopped commanding',
                               timeout=10)
    n = len(hw.cmds)
    ros_node.spin_for(0.5)
    assert len(hw.cmds) == n, 'the controller kept commanding without joint states'
    assert _close(hw.exchange(), [15.0, 15.0], rel=1e-2)
    ros_processes.wait_for_log(pid, r'joint states are back: commanding again')


def test_paper_gains_from_config_runtime_change_and_refusals(ros_processes, ros_node):
    pid = ros_processes.start('pid_controller', '--ros-args', '--params-file', str(CONFIG))
    ros_processes.wait_for_log(pid, r'pid_controller: joints')
    names = [f'gains.{j}.{k}' for j in JOINTS for k in ('p', 'i', 'd')]
    got = get_parameters(ros_node, 'pid_controller', *names, 'limits.right_finger_joint.max_position')
    assert [got[n] for n in names] == [300.0, 0.1, 14.0] * 2
    assert got['limits.right_finger_joint.max_position'] == pytest.approx(math.radians(30))

    hw = FakeHardware(ros_node)
    hw.set_reference([0.1, 0.1], expect=[30.0, 30.0])
    # a run-time gain change takes effect at the next sample
    (res,) = set_parameters(ros_node, 'pid_controller', **{'gains.right_finger_joint.p': 100.0})
    assert res.successful, res.reason
    assert _close(hw.exchange(), [10.0, 30.0], rel=1e-2)
    # invalid updates are refused with a reason, and nothing changes
    for update, reason in [({'gains.right_finger_joint.p': -5.0}, 'out of range'),
                           ({'gains.left_finger_joint.u_clamp': 0.0},
                            'gains.left_finger_joint.u_clamp = 0.0: must be a positive'),
                           ({'gains.left_finger_joint.u_clamp': 'big'}, 'must be a number'),
                           ({'gains.left_finger_joint.p': -3}, 'out of range'),
                           ({'gains.left_finger_joint.d': math.nan}, 'value: nan'),
                           ({'limits.left_finger_joint.min_position': 0.6}, 'min_position'),
                           ({'limits.left_finger_joint.max_position': 0.05},
                            'would be outside the new limits'),
                           ({'joint_names': ['a', 'b']}, 'read-only')]:
        (res,) = set_parameters(ros_node, 'pid_controller', **update)
        assert not res.successful, update
        assert reason in res.reason, (update, res.reason)
    assert _close(hw.exchange(), [10.0, 30.0], rel=1e-2)
    assert get_parameters(ros_node, 'pid_controller', 'gains.right_finger_joint.p') == \
        {'gains.right_finger_joint.p': 100.0}
    # an integer where a double is declared, as users type it: accepted as 200.0
    (res,) = set_parameters(ros_node, 'pid_controller', **{'gains.right_finger_joint.p': 200})
    assert res.successful, res.reason
    assert _close(hw.exchange(), [20.0, 30.0], rel=1e-2)
