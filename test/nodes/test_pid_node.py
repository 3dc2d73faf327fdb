"""pid_controller alone, with the test node as its hardware: bad input, watchdog, parameters."""

from __future__ import annotations

import math
import re
import signal
from pathlib import Path

import pytest
from node_helpers import JOINTS, deep_qos, get_parameters, reference_msg, ros_args, set_parameters

pytestmark = pytest.mark.ros

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'controller.yaml'


class FakeHardware:
    """Publishes joint states from the test node and collects the PID's answers."""

    def __init__(self, ros_node):
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        self.ros_node = ros_node
        self.JointState = JointState
        self.cmds = ros_node.subscribe('/effort_controller/commands', Float64MultiArray, deep_qos())
        self.js = ros_node.publisher('/joint_states', JointState)
        self.ref = ros_node.publisher('/pid_controller/reference', Float64MultiArray)
        self.t = 0.0
        ros_node.wait_for_subscribers(self.js, 1)
        ros_node.wait_for_subscribers(self.ref, 1)

    def state(self, position=(0.0, 0.0), velocity=(0.0, 0.0), stamp=None):
        msg = self.JointState(
            name=JOINTS, position=list(position), velocity=list(velocity), effort=[0.0, 0.0]
        )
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
    for bad, logged in [
        ([math.nan, 0.1], 'non-finite value nan at index 0'),
        ([0.1, math.inf], 'non-finite value inf at index 1'),
        ([0.1], 'expected 2 values, got 1'),
        ([1.0, 0.0], '1.0 rad for right_finger_joint is outside'),
    ]:
        hw.ref.publish(reference_msg(*bad))
        ros_processes.wait_for_log(pid, re.escape(logged), timeout=10)
        u = hw.exchange()
        assert _close(u, [30.0, -30.0]), (bad, u)
    # a bad joint state is dropped (no answer) with its value named; the next one answers
    n = len(hw.cmds)
    hw.js.publish(hw.state(position=(math.nan, 0.0)))
    ros_processes.wait_for_log(
        pid,
        r"dropped a joint state: .*non-finite position nan "
        r"for joint 'right_finger_joint'",
        timeout=10,
    )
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
    ros_processes.wait_for_log(
        pid,
        r'no valid /joint_states for 0\.\d+ s '
        r'\(joint_state_timeout_s = 0\.3 s\): stopped commanding',
        timeout=10,
    )
    n = len(hw.cmds)
    ros_node.spin_for(0.5)
    assert len(hw.cmds) == n, 'the controller kept commanding without joint states'
    assert _close(hw.exchange(), [15.0, 15.0], rel=1e-2)
    ros_processes.wait_for_log(pid, r'joint states are back: commanding again')


def test_paper_gains_from_config_runtime_change_and_refusals(ros_processes, ros_node):
    pid = ros_processes.start('pid_controller', '--ros-args', '--params-file', str(CONFIG))
    ros_processes.wait_for_log(pid, r'pid_controller: joints')
    names = [f'gains.{j}.{k}' for j in JOINTS for k in ('p', 'i', 'd')]
    got = get_parameters(
        ros_node, 'pid_controller', *names, 'limits.right_finger_joint.max_position'
    )
    assert [got[n] for n in names] == [300.0, 0.1, 14.0] * 2
    assert got['limits.right_finger_joint.max_position'] == pytest.approx(math.radians(30))

    hw = FakeHardware(ros_node)
    hw.set_reference([0.1, 0.1], expect=[30.0, 30.0])
    # a run-time gain change takes effect at the next sample
    (res,) = set_parameters(ros_node, 'pid_controller', **{'gains.right_finger_joint.p': 100.0})
    assert res.successful, res.reason
    assert _close(hw.exchange(), [10.0, 30.0], rel=1e-2)
    # invalid updates are refused with a reason, and nothing changes
    for update, reason in [
        (
            {'gains.right_finger_joint.p': -5.0},
            'gains.right_finger_joint.p = -5.0: must be >= 0.0 N*m/rad',
        ),
        (
            {'gains.left_finger_joint.u_clamp': 0.0},
            'gains.left_finger_joint.u_clamp = 0.0: must be > 0.0 N*m',
        ),
        ({'gains.left_finger_joint.u_clamp': 'big'}, "expected 'Type.DOUBLE' got 'Type.STRING'"),
        ({'gains.left_finger_joint.p': -3}, 'gains.left_finger_joint.p = -3.0: must be >= 0.0'),
        (
            {'gains.left_finger_joint.d': math.nan},
            'gains.left_finger_joint.d = nan: must be finite',
        ),
        ({'limits.left_finger_joint.min_position': 0.6}, 'min_position'),
        ({'limits.left_finger_joint.max_position': 0.05}, 'would be outside the new limits'),
        ({'joint_names': ['a', 'b']}, 'read-only'),
    ]:
        (res,) = set_parameters(ros_node, 'pid_controller', **update)
        assert not res.successful, update
        assert reason in res.reason, (update, res.reason)
    assert _close(hw.exchange(), [10.0, 30.0], rel=1e-2)
    assert get_parameters(ros_node, 'pid_controller', 'gains.right_finger_joint.p') == {
        'gains.right_finger_joint.p': 100.0
    }
    # an integer where a double is declared, as users type it: accepted as 200.0
    (res,) = set_parameters(ros_node, 'pid_controller', **{'gains.right_finger_joint.p': 200})
    assert res.successful, res.reason
    assert _close(hw.exchange(), [20.0, 30.0], rel=1e-2)


def _describe(ros_node, node_name, *names):
    """``{name: ParameterType}`` as ``ros2 param describe`` gets it (DescribeParameters)."""
    from rcl_interfaces.srv import DescribeParameters

    res = ros_node.call_service(
        DescribeParameters,
        f'/{node_name}/describe_parameters',
        DescribeParameters.Request(names=list(names)),
    )
    return {n: d.type for n, d in zip(names, res.descriptors)}


def _stored_types(ros_node, node_name, *names):
    """``{name: ParameterValue.type}`` as ``ros2 param get`` / ``dump`` read them."""
    from rcl_interfaces.srv import GetParameters

    res = ros_node.call_service(
        GetParameters, f'/{node_name}/get_parameters', GetParameters.Request(names=list(names))
    )
    return {n: v.type for n, v in zip(names, res.values)}


def test_declared_doubles_stay_doubles(ros_processes, ros_node, tmp_path):
    """``ros2 param set /pid_controller gains.<joint>.p 300`` stores 300.0; a refused set
    (``p true``, ``max_dt_s 0``) leaves the value and its type as they were; an integer
    in a parameter file (``p: 300``) starts as a double. The services are the ones
    ``ros2 param set/get/describe/dump`` call."""
    from rcl_interfaces.msg import ParameterType

    DOUBLE = ParameterType.PARAMETER_DOUBLE
    params = tmp_path / 'int_gains.yaml'
    params.write_text(
        'pid_controller:\n  ros__parameters:\n    gains:\n'
        '      left_finger_joint: {p: 250, u_clamp: 400}\n'
    )
    pid = ros_processes.start('pid_controller', '--ros-args', '--params-file', str(params))
    ros_processes.wait_for_log(pid, r'pid_controller: joints')
    p, left = 'gains.right_finger_joint.p', 'gains.left_finger_joint.p'
    names = (p, left, 'gains.left_finger_joint.u_clamp', 'max_dt_s')
    assert get_parameters(ros_node, 'pid_controller', left, 'gains.left_finger_joint.u_clamp') == {
        left: 250.0,
        'gains.left_finger_joint.u_clamp': 400.0,
    }
    assert set(_stored_types(ros_node, 'pid_controller', *names).values()) == {DOUBLE}
    (res,) = set_parameters(ros_node, 'pid_controller', **{p: 300})  # an integer
    assert res.successful, res.reason
    got = get_parameters(ros_node, 'pid_controller', p)[p]
    assert got == 300.0 and isinstance(got, float)
    for update in ({p: True}, {'max_dt_s': 0}, {p: 'high'}, {p: -1}):
        (res,) = set_parameters(ros_node, 'pid_controller', **update)
        assert not res.successful, update
    assert _describe(ros_node, 'pid_controller', *names) == dict.fromkeys(names, DOUBLE)
    assert _stored_types(ros_node, 'pid_controller', *names) == dict.fromkeys(names, DOUBLE)
    assert get_parameters(ros_node, 'pid_controller', p, 'max_dt_s') == {p: 300.0, 'max_dt_s': 0.05}


def _sim_time(clock_msgs) -> float:
    c = clock_msgs[-1].clock if clock_msgs else None
    return -1.0 if c is None else c.sec + c.nanosec * 1e-9


def test_a_restarted_controller_restarts_the_loop_and_the_stall_is_explained(
    ros_processes, ros_node
):
    """Ctrl-C on pid_controller mid-loop: gripper_sim says once why the loop stands (no
    controller), not once a second; the restarted controller says in one line what it
    waits for (never "stopped commanding": it never commanded), the simulator then
    names that cause; the reference, published once, restarts the loop, and each
    accepted reference is logged. A controller started with its reference by parameter
    resumes with no message at all."""
    from rosgraph_msgs.msg import Clock

    sim_time = ('--ros-args', '-p', 'use_sim_time:=true', '-p', 'joint_state_timeout_s:=0.3')
    sim = ros_processes.start(
        'gripper_sim', *ros_args(pacing='lockstep', use_sim_time=True, answer_timeout_s=0.2)
    )
    pid = ros_processes.start('pid_controller', *sim_time)
    ros_processes.wait_for_log(pid, r'waiting for a reference on /pid_controller/reference')
    assert 'reference [0.0, 0.0] deg' not in pid.output()
    clock = ros_node.subscribe('/clock', Clock, deep_qos(best_effort=True))
    from std_msgs.msg import Float64MultiArray

    ref = ros_node.publisher('/pid_controller/reference', Float64MultiArray)

    def publish_once(*d):
        ros_node.wait_for_subscribers(ref, 1, timeout=60)
        ref.publish(reference_msg(*[math.radians(v) for v in d]))

    publish_once(6.0, 6.0)
    ros_node.wait_for(lambda: _sim_time(clock) > 0.05, timeout=60, what='the loop to run')
    publish_once(8.0, 8.0)
    ros_processes.wait_for_log(
        pid,
        r'reference \[8\.0, 8\.0\] deg accepted '
        r'\(was \[6\.0, 6\.0\] deg\)',
        timeout=20,
    )

    ros_processes.kill(pid, signal.SIGINT)
    assert ros_processes.wait_for_exit(pid, 20) == 0, pid.describe()
    ros_processes.wait_for_log(
        sim,
        r'no torque command answered .*: no controller: nothing '
        r'publishes /effort_controller/commands',
        timeout=20,
    )
    ros_node.spin_for(3.0)  # 15 answer timeouts of 0.2 s: one line, not 15 or 3
    stalls = re.findall(r'no torque command answered', sim.output())
    assert len(stalls) == 1, sim.output()
    frozen = _sim_time(clock)

    pid2 = ros_processes.start('pid_controller', *sim_time)
    ros_processes.wait_for_log(
        pid2,
        r'waiting for a reference on /pid_controller/reference: '
        r'nothing is commanded until one arrives',
    )
    ros_processes.wait_for_log(
        sim,
        r'none answering: a pid_controller waiting for its first '
        r'reference',
        timeout=20,
    )
    ros_node.spin_for(1.0)
    assert 'stopped commanding' not in pid2.output(), pid2.output()
    assert _sim_time(clock) == frozen
    publish_once(6.0, 6.0)
    ros_node.wait_for(
        lambda: _sim_time(clock) > frozen + 0.05,
        timeout=60,
        what='the loop to run again with the restarted controller',
    )
    ros_processes.wait_for_log(pid2, r'first reference \[6\.0, 6\.0\] deg: commanding')
    ros_processes.wait_for_log(sim, r'a torque command answered again after \d+\.\d s', timeout=20)

    # the reference by parameter: a restarted controller resumes by itself
    ros_processes.kill(pid2, signal.SIGINT)
    assert ros_processes.wait_for_exit(pid2, 20) == 0, pid2.describe()
    ros_node.spin_for(1.0)
    frozen = _sim_time(clock)
    pid3 = ros_processes.start(
        'pid_controller',
        *sim_time,
        '-p',
        'wait_for_reference:=false',
        '-p',
        'initial_reference:=[0.1, 0.1]',
    )
    ros_processes.wait_for_log(
        pid3,
        r'reference \[5\.73, 5\.73\] deg \(initial_reference\): '
        r'commanding',
    )
    ros_node.wait_for(
        lambda: _sim_time(clock) > frozen + 0.05,
        timeout=60,
        what='the loop to resume from initial_reference',
    )
    assert sim.running()
