"""What ``sequence.launch.py`` starts, started here as ``launch_ros`` would start it.

``launch`` is not on PyPI, so ``ros2 launch`` cannot run on this machine; the
processes it would start can. Every node of this package that
``sim.launch.py`` and ``sequence.launch.py`` describe is started from the
launch files' own executables, names, parameter files and parameters (their
substitutions performed for the arguments below; ``robot_state_publisher``
and RViz are not on PyPI and are left out), as separate processes over DDS.
The real nodes then accept every parameter the launch sets, with its type,
and play a sequence to the end: the sequencer exits 0 after every motion,
which is what ends ``sequence.launch.py``. Under every launch file each node
name is in the graph once (``ros2 node list`` warns of nodes that share an
exact name): the launch's ``name=`` is a process-wide ``__node:=`` remap, and
a helper node (the predictor's hidden input) must not take it.
"""

from __future__ import annotations

import math
from collections import Counter

import pytest
from launch_structure import REPO, calls, defaults, launch_description, node_command
from node_helpers import deep_qos, motion_starts, stamp_s

pytestmark = pytest.mark.ros

#: The launch files' default pacing (synchronous, real-time factor 1): every node keeps
#: up with a 1 kHz loop (uncapped lockstep outruns the object-frame republisher and the
#: test's own subscriptions on a small machine); a short hold keeps the run to 2.4 s.
ARGS = {'pacing': 'synchronous', 'hold_s': '0.3'}


def assert_one_node_per_name(ros_node, commands):
    """Every launched node in the graph, under its launch name, and no name twice.

    ``commands`` are :func:`node_command`'s ``(executable, argv)``; the graph's
    names are what ``ros2 node list -a`` lists (hidden ``_`` nodes included).
    """
    launched = {argv[argv.index('-r') + 1].split(':=', 1)[1] for _, argv in commands}
    # the predictor's input node comes once it is ready (after its first solve)
    expected = launched | ({'_pose_predictor_input'} if 'pose_predictor' in launched else set())
    ros_node.wait_for(
        lambda: expected <= set(ros_node.node.get_node_names()),
        timeout=300,
        what=f'nodes {sorted(expected)} in the graph, each under its own name',
    )
    ros_node.spin_for(1.0)  # discovery of the processes' other nodes, if any
    graph = ros_node.node.get_node_names_and_namespaces()
    twice = {k: c for k, c in Counter(graph).items() if c > 1}
    assert not twice, f'node names in the graph more than once: {twice} (graph {graph})'


def test_sequence_launch_processes_play_the_sequence_and_exit(ros_processes, ros_node):
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState

    simulated = ros_node.subscribe('/object_pose/simulated', PoseStamped, deep_qos(), raw=True)
    object_joints = ros_node.subscribe('/object_joint_states', JointState, deep_qos(), raw=True)
    sim = launch_description(REPO / 'launch' / 'sim.launch.py')
    seq = launch_description(REPO / 'launch' / 'sequence.launch.py')
    args = {**defaults(sim), **defaults(seq), **ARGS}
    commands = [
        c
        for n in calls(sim, 'Node') + calls(seq, 'Node')
        if (c := node_command(n, args)) is not None
    ]
    started = [exe for exe, _ in commands]
    assert sorted(started) == [
        'grasp_sequencer',
        'gripper_sim',
        'object_joint_states',
        'pid_controller',
        'pose_predictor',
    ]
    procs = {exe: ros_processes.start(exe, *argv) for exe, argv in commands[:-1]}
    assert commands[-1][0] == 'grasp_sequencer'
    # sim.launch.py's nodes first, one name each, then the sequencer that ends the run
    assert_one_node_per_name(ros_node, commands[:-1])
    procs['grasp_sequencer'] = ros_processes.start(*commands[-1][:1], *commands[-1][1])
    sequencer = procs['grasp_sequencer']
    ros_node.wait_for(
        lambda: not sequencer.running(),
        timeout=300,
        what='the sequencer to play the sequence and exit',
    )
    assert ros_processes.wait_for_exit(sequencer, 5) == 0, ros_processes.describe()
    starts = motion_starts(sequencer.stdout())
    assert [k for k, _, _ in starts] == list(range(1, 9)), sequencer.stdout()
    # hold_s reached the sequencer as a float: the motions start 0.3 s apart
    t = [t for _, t, _ in starts]
    assert [b - a for a, b in zip(t, t[1:])] == pytest.approx([0.3] * 7, abs=1e-6)
    for exe, p in procs.items():
        if exe != 'grasp_sequencer':
            assert p.running(), f'{exe} stopped before the sequence ended:\n{p.describe()}'
    # the object's frame follows the simulated pose: same stamp, same x, y, theta
    ros_node.spin_for(0.5)
    by_stamp = {stamp_s(s): s.pose for s in simulated}
    matched = 0
    for js in object_joints:
        pose = by_stamp.get(stamp_s(js))
        if pose is not None:
            theta = 2.0 * math.atan2(pose.orientation.z, pose.orientation.w)
            assert list(js.position) == pytest.approx(
                [pose.position.x, pose.position.y, theta], abs=1e-12
            )
            matched += 1
    assert matched > 100, (len(simulated), len(object_joints), matched)


def test_hardware_launch_processes_close_the_loop_on_the_dc_motor(ros_processes, ros_node):
    """hardware.launch.py's default driver, PID and predictor: a reference is followed.

    The DC-motor stand-in has no object, so the joints go where the PID sends
    them; the predictor answers the joint states it publishes.
    """
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    ld = launch_description(REPO / 'launch' / 'hardware.launch.py')
    args = {**defaults(ld), 'pacing': 'lockstep'}
    commands = [c for n in calls(ld, 'Node') if (c := node_command(n, args)) is not None]
    assert sorted(exe for exe, _ in commands) == [
        'dc_motor_driver',
        'pid_controller',
        'pose_predictor',
    ]
    for exe, argv in commands:
        ros_processes.start(exe, *argv)
    assert_one_node_per_name(ros_node, commands)
    ref = ros_node.publisher('/pid_controller/reference', Float64MultiArray)
    ros_node.wait_for_subscribers(ref, 1, timeout=60)
    target = 0.1  # rad, both joints
    ref.publish(Float64MultiArray(data=[target, target]))  # the PID keeps the last one
    near = ros_node.wait_for_message(
        '/joint_states',
        JointState,
        timeout=120,
        predicate=lambda m: (
            len(m.position) == 2 and all(abs(p - target) < 0.01 for p in m.position)
        ),
    )
    assert list(near.name) == ['right_finger_joint', 'left_finger_joint']
    ros_node.wait_for_message('/object_pose/predicted', PoseStamped, timeout=60)
