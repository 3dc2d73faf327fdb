"""Node-side robustness (issue 12): bad joint states and commands, a sequencer killed mid-run.

Real executables over DDS, the test node as the other side:

* (NaN on ``/joint_commands`` into gripper_sim: test_hardware_nodes.py,
  test_sim_takes_torques_by_name_on_joint_commands;)
* a NaN velocity, a joint state missing a joint, one with an extra joint: into
  pid_controller (dropped and named / dropped and named / answered), pose_predictor
  (positions only: missing joint dropped and named, extra joint ignored) and
  grasp_sequencer (dropped and named, not counted);
* killing grasp_sequencer in the middle of Table II: it exits promptly, the loop keeps
  running on the last reference (the PID holds it), and a new sequencer starts over.
"""

from __future__ import annotations

import math
import signal

import numpy as np
import pytest
from node_helpers import JOINTS, deep_qos, stamp_s
from test_pid_node import FakeHardware

pytestmark = pytest.mark.ros

LOCKSTEP = ('--ros-args', '-p', 'pacing:=lockstep', '-p', 'use_sim_time:=true')
SIMTIME = ('--ros-args', '-p', 'use_sim_time:=true')


def _js(JointState, names, position, velocity, t):
    msg = JointState(
        name=list(names),
        position=list(position),
        velocity=list(velocity),
        effort=[0.0] * len(names),
    )
    msg.header.stamp.sec = int(t)
    msg.header.stamp.nanosec = int(round((t % 1.0) * 1e9))
    return msg


def test_pid_drops_nan_velocity_and_missing_joints_and_ignores_extra_ones(ros_processes, ros_node):
    pid = ros_processes.start('pid_controller')
    ros_processes.wait_for_log(pid, r'pid_controller: joints')
    hw = FakeHardware(ros_node)
    hw.set_reference([0.1, -0.1], expect=[30.0, -30.0])
    n = len(hw.cmds)
    hw.js.publish(hw.state(velocity=(0.0, math.nan)))
    ros_processes.wait_for_log(
        pid,
        r"dropped a joint state: .*velocity nan for joint "
        r"'left_finger_joint'",
        timeout=10,
    )
    hw.js.publish(_js(hw.JointState, [JOINTS[0]], [0.0], [0.0], hw.t + 0.001))
    ros_processes.wait_for_log(
        pid,
        r"dropped a joint state: .*missing joint "
        r"'left_finger_joint'",
        timeout=10,
    )
    ros_node.spin_for(0.3)
    assert len(hw.cmds) == n  # neither was answered
    # an extra joint (and another order) is ignored: answered by name
    hw.t += 0.001
    extra = _js(
        hw.JointState, ['wrist', JOINTS[1], JOINTS[0]], [9.0, 0.0, 0.0], [0.0, 0.0, 0.0], hw.t
    )
    u = hw.exchange(extra)
    assert u == pytest.approx([30.0, -30.0], rel=1e-3)
    assert pid.running()


def test_predictor_needs_positions_by_name_only(ros_processes, ros_node):
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState

    pred = ros_processes.start('pose_predictor')
    ros_processes.wait_for_log(pred, r'pose_predictor: ready')
    poses = ros_node.subscribe('/object_pose/predicted', PoseStamped, deep_qos())
    pub = ros_node.publisher('/joint_states', JointState, deep_qos())
    ros_node.wait_for_subscribers(pub, 1)
    a = math.radians(6.0)
    # missing a joint: dropped, named, nothing published
    pub.publish(_js(JointState, [JOINTS[0]], [a], [0.0], 1.0))
    ros_processes.wait_for_log(
        pred,
        r"dropped a joint state: .*missing joint "
        r"'left_finger_joint'",
        timeout=10,
    )
    ros_node.spin_for(0.3)
    assert not poses
    # an extra joint, listed first: ignored, the pose of (6, 6) deg is published
    ros_node.wait_for(
        lambda: (
            poses
            or pub.publish(
                _js(JointState, ['wrist', JOINTS[1], JOINTS[0]], [1.0, a, a], [0.0] * 3, 2.0)
            )
        ),
        timeout=20,
        what='a pose for a joint state with an extra joint',
    )
    p = poses[-1].pose.position
    assert abs(p.x) < 1e-9 and 0.07 < p.y < 0.08  # the symmetric grasp
    # a NaN velocity: the predictor reads positions only, but a present field is validated
    # (messages.joint_state_to_arrays): the state is dropped with the value named
    pub.publish(_js(JointState, JOINTS, [a, a], [math.nan, 0.0], 3.0))
    ros_processes.wait_for_log(pred, r"dropped a joint state: .*velocity nan", timeout=10)
    assert pred.running()


def test_sequencer_names_bad_joint_states_and_a_kill_mid_sequence_leaves_the_loop_running(
    ros_processes, ros_node
):
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    # synchronous at real-time factor 0.25: each 1 s motion lasts 4 s of wall time, so
    # the test can act inside motion 2 on a loaded machine (lockstep plays it in ~0.5 s)
    ros_processes.start('gripper_sim', '--ros-args', '-p', 'real_time_factor:=0.25')
    pid = ros_processes.start('pid_controller', *SIMTIME)
    ros_processes.wait_for_log(pid, r'pid_controller: joints')
    js = ros_node.subscribe('/joint_states', JointState, deep_qos())
    refs = ros_node.subscribe('/pid_controller/reference', Float64MultiArray, deep_qos())
    seq = ros_processes.start('grasp_sequencer', *SIMTIME)
    ros_processes.wait_for_log(seq, r'motion 2/8 start', timeout=120)
    ros_node.wait_for(lambda: js, timeout=20, what='joint states reaching the test node')
    # a joint state missing a joint, published as if by the hardware: named, not counted
    bad = ros_node.publisher('/joint_states', JointState)
    ros_node.wait_for_subscribers(bad, 2)
    ros_node.wait_for(
        lambda: (
            'dropped a joint state' in seq.output()
            or bad.publish(_js(JointState, [JOINTS[0]], [0.0], [0.0], stamp_s(js[-1])))
        ),
        timeout=20,
        what='the sequencer to name the bad joint state',
    )
    assert "missing joint 'left_finger_joint'" in seq.output()
    # (the sequencer republishes its reference every 0.5 s: wait until the test node has it)
    ros_node.wait_for(
        lambda: refs and np.allclose(np.degrees(refs[-1].data), [20.0, -10.0]),
        timeout=20,
        what="motion 2's reference at the test node",
    )
    # killed in motion 2 (20, -10) deg: it exits at once ...
    ros_processes.kill(seq, signal.SIGINT)
    assert ros_processes.wait_for_exit(seq, 10) == 0, seq.describe()
    assert 'done: 8 motions' not in seq.stdout() and 'motion 3/8' not in seq.stdout()
    # ... and the loop keeps running on the last reference: simulated time goes on and the
    # joints settle near it (offset <= 1.5 deg, as in Table II)
    t_kill = stamp_s(js[-1])
    ros_node.wait_for(
        lambda: stamp_s(js[-1]) > t_kill + 1.5,
        timeout=60,
        what='1.5 s more of simulated time after the kill',
    )
    q = np.degrees(js[-1].position)
    assert np.all(np.abs(q - [20.0, -10.0]) < 1.5), q
    assert pid.running()
    # a new sequencer starts over from motion 1
    n_refs = len(refs)
    seq2 = ros_processes.start('grasp_sequencer', *SIMTIME)
    ros_processes.wait_for_log(seq2, r'motion 1/8 start', timeout=60)
    ros_node.wait_for(
        lambda: any(np.degrees(r.data) == pytest.approx([6.0, 6.0]) for r in refs[n_refs:]),
        timeout=20,
        what='the restarted sequence to command motion 1',
    )
    ros_processes.kill(seq2, signal.SIGINT)
    ros_processes.wait_for_exit(seq2, 10)
