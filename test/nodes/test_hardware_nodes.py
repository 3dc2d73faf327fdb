"""gripper_sim and dc_motor_driver: bad torques, stale torques, kill/restart, reset, the swap,
in-process composition."""

from __future__ import annotations

import math
import re
import signal
import sys

import numpy as np
import pytest
from node_helpers import (
    JOINTS,
    deep_qos,
    deg,
    keep_publishing_reference,
    matched_publisher,
    planar,
    prediction_and_its_state,
    reference_msg,
    ros_args,
    set_parameters,
    stamp_s,
    start_sim,
)

pytestmark = pytest.mark.ros

LOCKSTEP = ('-p', 'pacing:=lockstep', '-p', 'use_sim_time:=true')
SIMTIME = ('--ros-args', '-p', 'use_sim_time:=true')


def _clock_time(clock_msgs):
    if not clock_msgs:
        return -1.0
    c = clock_msgs[-1].clock
    return c.sec + c.nanosec * 1e-9


def _torque(data):
    from std_msgs.msg import Float64MultiArray

    return Float64MultiArray(data=[float(v) for v in data])


def test_sim_refuses_bad_torques_clamps_large_ones_and_refuses_bad_parameters(
    ros_processes, ros_node
):
    sim, js = start_sim(
        ros_processes,
        ros_node,
        state_rate_hz=100.0,
        pacing='free_run',
        torque_timeout_s=60.0,
        max_abs_torque=2.0,
    )
    pub = matched_publisher(ros_node, '/effort_controller/commands')
    ros_node.wait_for(
        lambda: js and list(js[-1].effort) == [0.0, 0.0], what='zero effort before any command'
    )
    ros_node.wait_for(
        lambda: list(js[-1].effort) == [0.5, 0.5] or pub.publish(_torque([0.5, 0.5])),
        what='effort 0.5',
    )
    for bad, logged in [
        ([math.nan, 0.5], 'non-finite value nan at index 0'),
        ([0.5, -math.inf], 'non-finite value -inf at index 1'),
        ([0.5], 'expected 2 values, got 1'),
    ]:
        pub.publish(_torque(bad))
        ros_processes.wait_for_log(sim, re.escape(logged), timeout=10)
        n = len(js)
        ros_node.wait_for(lambda: len(js) > n + 2, what='more joint states')
        assert list(js[-1].effort) == [0.5, 0.5], (bad, js[-1].effort)
    assert 'keeping the last valid torques ([0.5 0.5] N·m)' in sim.output()
    # beyond max_abs_torque: clamped to the limit (as ros2_control's limit enforcement)
    pub.publish(_torque([1.0e6, -0.25]))
    ros_processes.wait_for_log(sim, re.escape('beyond max_abs_torque = 2 N·m: clamped'), timeout=10)
    ros_node.wait_for(lambda: list(js[-1].effort) == [2.0, -0.25], what='clamped effort')
    # run-time parameters: validated, refused with a reason
    for update, reason in [
        ({'on_answer_timeout': 'sometimes'}, "must be one of"),
        ({'max_abs_torque': -1.0}, 'out of range'),
        ({'pacing': 'lockstep'}, 'read-only'),
    ]:
        (res,) = set_parameters(ros_node, 'gripper_sim', **update)
        assert not res.successful and reason in res.reason, (update, res.reason)
    (res,) = set_parameters(ros_node, 'gripper_sim', max_abs_torque=0.1)
    assert res.successful, res.reason
    # (the same kind of fault is logged at most once a second: keep sending)
    ros_node.node.create_timer(0.2, lambda: pub.publish(_torque([0.2, 0.2])))
    # (the free fingers pushed by held torques may since have left the model's validity:
    # the clamp is checked where it is decided, in the node's log)
    ros_node.wait_for(
        lambda: 'beyond max_abs_torque = 0.1 N·m: clamped' in sim.output(),
        what='the new limit to apply',
    )
    assert sim.running()


def test_sim_holds_zero_torque_when_torques_go_stale(ros_processes, ros_node):
    from diagnostic_msgs.msg import DiagnosticArray

    sim, js = start_sim(
        ros_processes,
        ros_node,
        state_rate_hz=100.0,
        pacing='free_run',
        torque_timeout_s=0.3,
        diagnostics_period_s=0.2,
    )
    diags = ros_node.subscribe('/diagnostics', DiagnosticArray)
    pub = matched_publisher(ros_node, '/effort_controller/commands')
    timer = ros_node.node.create_timer(0.05, lambda: pub.publish(_torque([0.4, 0.4])))
    ros_node.wait_for(lambda: js and list(js[-1].effort) == [0.4, 0.4], what='effort 0.4')
    ros_node.spin_for(0.5)
    assert list(js[-1].effort) == [0.4, 0.4]
    timer.cancel()
    ros_processes.wait_for_log(
        sim,
        r'no valid torque command for 0\.\d+ s '
        r'\(torque_timeout_s = 0\.3 s\): holding zero torque',
    )
    ros_node.wait_for(lambda: list(js[-1].effort) == [0.0, 0.0], what='zero effort')
    ros_node.wait_for(
        lambda: any('holding zero torque' in d.status[0].message for d in diags),
        what='/diagnostics to say so',
    )


def test_killing_a_node_never_hangs_the_other_and_restart_resumes(ros_processes, ros_node):
    from rosgraph_msgs.msg import Clock

    sim = ros_processes.start('gripper_sim', '--ros-args', *LOCKSTEP, '-p', 'answer_timeout_s:=0.3')
    pid = ros_processes.start('pid_controller', *SIMTIME, '-p', 'joint_state_timeout_s:=0.3')
    clock = ros_node.subscribe('/clock', Clock, deep_qos(best_effort=True))
    keep_publishing_reference(ros_node, *deg(6, 6))
    ros_node.wait_for(lambda: _clock_time(clock) > 0.05, what='simulated time to run')

    # the controller dies: the simulator reports the unanswered state, keeps serving
    ros_processes.kill(pid, signal.SIGKILL)
    ros_processes.wait_for_exit(pid, 10)
    ros_processes.wait_for_log(
        sim,
        r'lockstep: no torque command answered the state at '
        r't = \d+\.\d+ s for \d+\.\d s \(answer_timeout_s = 0\.3 s',
    )
    ros_node.spin_for(0.5)  # take what was published before the kill
    frozen = _clock_time(clock)
    ros_node.spin_for(0.5)
    assert _clock_time(clock) == frozen, 'time advanced with no controller'
    assert sim.running()
    # ... and a restarted controller resumes the loop
    pid2 = ros_processes.start('pid_controller', *SIMTIME, '-p', 'joint_state_timeout_s:=0.3')
    ros_node.wait_for(
        lambda: _clock_time(clock) > frozen + 0.05,
        timeout=30,
        what='the loop to resume with the restarted controller',
    )

    # the simulator dies: the controller stops commanding and says so, keeps running
    ros_processes.kill(sim, signal.SIGKILL)
    ros_processes.wait_for_exit(sim, 10)
    ros_processes.wait_for_log(pid2, r'stopped commanding')
    assert pid2.running()
    clock.clear()
    ros_processes.start('gripper_sim', '--ros-args', *LOCKSTEP)
    ros_node.wait_for(
        lambda: _clock_time(clock) > 0.05,
        timeout=30,
        what='the loop to resume with the restarted simulator',
    )
    ros_processes.wait_for_log(pid2, r'joint-state time went back .*resetting the integral')


def test_reset_service_markers_wrenches_and_truth(ros_processes, ros_node):
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger
    from visualization_msgs.msg import MarkerArray

    ros_processes.start('gripper_sim', '--ros-args', *LOCKSTEP)
    ros_processes.start('pid_controller', *SIMTIME)
    js = ros_node.subscribe('/joint_states', JointState, deep_qos())
    markers = ros_node.subscribe('/gripper_sim/markers', MarkerArray)
    wrench = ros_node.subscribe('/fingertip/right/wrench', WrenchStamped)
    truth = ros_node.subscribe('/object_pose/simulated', PoseStamped, deep_qos())
    keep_publishing_reference(ros_node, *deg(6, 6))
    ros_node.wait_for(lambda: js and stamp_s(js[-1]) > 0.3, timeout=40, what='0.3 s simulated')
    assert np.degrees(js[-1].position) == pytest.approx([6.0, 6.0], abs=1.0)
    ros_node.wait_for(lambda: markers and wrench, what='markers and wrenches')
    assert [m.id for m in markers[-1].markers] == [0, 1, 2, 3, 4]
    assert wrench[-1].header.frame_id == 'gripper_base'
    assert wrench[-1].wrench.force.x < -1.0  # the right fingertip pushes the object left
    x, y, th = planar(truth[-1])
    assert abs(x) < 1e-6 and 0.06 < y < 0.08

    res = ros_node.call_service(Trigger, '/gripper_sim/reset')
    assert res.success and 'initial state' in res.message
    ros_node.wait_for(lambda: stamp_s(js[-1]) < 0.05, what='a state from t = 0 again')
    after = [s for s in js if stamp_s(s) == 0.0]
    # the default initial state: the held grasp at initial_grasp_deg = (6, 6)
    assert after and np.allclose(after[-1].position, deg(6, 6), atol=1e-12)
    ros_node.wait_for(lambda: stamp_s(js[-1]) > 0.1, timeout=30, what='the loop after reset')


def test_swap_dc_motor_driver_for_the_simulator(ros_processes, ros_node):
    """The PID and predictor run unchanged against a plant of a different kind."""
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState

    from soft_gripper.core.equilibrium import EquilibriumSolver
    from soft_gripper.io.scene_files import load_scene

    drv = ros_processes.start('dc_motor_driver')  # synchronous at real-time factor 1
    ros_processes.start('pid_controller', *SIMTIME)
    ros_processes.start('pose_predictor', *SIMTIME)
    ros_processes.wait_for_log(drv, r'dc_motor_driver: J = ')
    js = ros_node.subscribe('/joint_states', JointState, deep_qos(), raw=True)
    pred = ros_node.subscribe('/object_pose/predicted', PoseStamped, deep_qos())
    keep_publishing_reference(ros_node, *deg(6, 4))
    ros_node.wait_for(lambda: js and stamp_s(js[-1]) > 1.0, timeout=60, what='1 s simulated')
    assert not ros_node.node.count_publishers('/object_pose/simulated')
    # no load on the motors: the PID reaches the reference (no proportional offset)
    assert np.degrees(js[-1].position) == pytest.approx([6.0, 4.0], abs=0.05)
    p, state = prediction_and_its_state(ros_node, pred, js, after_s=0.9)
    q = state.position
    scene = load_scene()
    r = EquilibriumSolver(params=scene.gripper, effects=scene.effects, kappa=scene.kappa()).solve(
        *q
    )
    np.testing.assert_allclose(planar(p), r.pose, atol=1e-9)


def test_in_process_composition(ros_processes, ros_node):
    """Simulator, PID and predictor as three nodes in one process and one executor."""
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState

    proc = ros_processes.start_command(
        [sys.executable, '-m', 'soft_gripper.nodes.composed', '--ros-args', *LOCKSTEP],
        name='composed',
    )
    ros_processes.wait_for_log(proc, r'pose_predictor: ready')
    js = ros_node.subscribe('/joint_states', JointState, deep_qos())
    pred = ros_node.subscribe('/object_pose/predicted', PoseStamped)
    keep_publishing_reference(ros_node, *deg(6, 6))
    ros_node.wait_for(lambda: js and stamp_s(js[-1]) > 0.4, timeout=60, what='0.4 s simulated')
    # Regression value, from another method: 5.459 deg is where the offline continuous-time
    # run (`soft-gripper simulate table2`, no actuator inertia, rodas4) settles in motion 1;
    # the settled grasp does not depend on inertia, so the 1 kHz node loop must agree.
    assert np.degrees(js[-1].position) == pytest.approx([5.46, 5.46], abs=0.1)
    ros_node.wait_for(lambda: pred, what='a predicted pose')
    # the graph learns node names after their endpoints: wait, bounded
    ros_node.wait_for(
        lambda: (
            set(ros_node.node.get_node_names())
            >= {'gripper_sim', 'pid_controller', 'pose_predictor'}
        ),
        timeout=20,
        what='the three composed nodes in the graph',
    )


def test_sim_takes_torques_by_name_on_joint_commands(ros_processes, ros_node):
    """The optional /joint_commands input (topic_based_ros2_control): efforts matched by
    joint name, whatever the order; a message naming an unknown joint set, or with a NaN
    effort, is dropped."""
    from sensor_msgs.msg import JointState

    sim, js = start_sim(
        ros_processes, ros_node, state_rate_hz=100.0, pacing='free_run', torque_timeout_s=60.0
    )
    pub = matched_publisher(ros_node, '/joint_commands', JointState)
    cmd = JointState(name=[JOINTS[1], JOINTS[0]], effort=[0.2, 0.4])  # left first
    ros_node.wait_for(
        lambda: (js and list(js[-1].effort) == [0.4, 0.2]) or pub.publish(cmd),
        what='efforts applied by name (right 0.4, left 0.2)',
    )
    pub.publish(JointState(name=['elbow', 'wrist'], effort=[1.0, 1.0]))
    ros_processes.wait_for_log(sim, r'/joint_commands.*right_finger_joint', timeout=10)
    # a NaN effort is dropped with the topic and the value named (issue 12)
    pub.publish(JointState(name=JOINTS, effort=[math.nan, 0.1]))
    ros_processes.wait_for_log(sim, r'/joint_commands.*nan', timeout=10)
    n = len(js)
    ros_node.wait_for(lambda: len(js) > n + 5, what='more joint states')
    assert list(js[-1].effort) == [0.4, 0.2]
    assert np.all(np.isfinite(js[-1].position))
    assert sim.running()


def test_killing_the_predictor_leaves_the_loop_running_and_a_restart_resumes(
    ros_processes, ros_node
):
    """The predictor only listens: killing it never stalls the control loop, and a new one
    picks up the joint states and publishes again."""
    from geometry_msgs.msg import PoseStamped
    from rosgraph_msgs.msg import Clock

    ros_processes.start('gripper_sim', '--ros-args', *LOCKSTEP)
    ros_processes.start('pid_controller', *SIMTIME)
    pred = ros_processes.start('pose_predictor', *SIMTIME)
    clock = ros_node.subscribe('/clock', Clock, deep_qos(best_effort=True))
    poses = ros_node.subscribe('/object_pose/predicted', PoseStamped, deep_qos())
    keep_publishing_reference(ros_node, *deg(6, 6))
    ros_node.wait_for(lambda: len(poses) > 5, timeout=30, what='predicted poses')
    ros_processes.kill(pred, signal.SIGKILL)
    ros_processes.wait_for_exit(pred, 10)
    t_kill = _clock_time(clock)
    ros_node.wait_for(
        lambda: _clock_time(clock) > t_kill + 0.1,
        timeout=30,
        what='simulated time to go on without the predictor',
    )
    poses.clear()
    ros_processes.start('pose_predictor', *SIMTIME)
    ros_node.wait_for(lambda: len(poses) > 5, timeout=30, what='the restarted predictor to publish')
    assert stamp_s(poses[-1]) > t_kill


#: The three plants of the swap, all on the wall clock (a real drive cannot be lockstepped),
#: at 200 Hz: the PID in Python over DDS keeps up with that on a loaded two-core machine.
#: gripper_sim and dc_motor_driver get the emulated drives' joint-side inertia, so that the
#: paper's K_D stays stable with a loop delay of a few periods (docs/real_gripper.md).
SWAP_PLANTS = {
    'gripper_sim': dict(pacing='free_run', state_rate_hz=200.0, actuator_inertia=0.5),
    'dc_motor_driver': dict(pacing='free_run', state_rate_hz=200.0, inertia=0.5, damping=20.0),
    'cia402_driver': {},
}


def test_swap_three_plants_under_the_same_controller_processes(ros_processes, ros_node, tmp_path):
    """One pid_controller and one pose_predictor process, never restarted, and the same
    grasp_sequencer command line, against gripper_sim, dc_motor_driver and cia402_driver
    (emulated CiA 402 drives over an SLCAN pty) in turn."""
    from cia402_helpers import start_driver, start_emulator
    from geometry_msgs.msg import PoseStamped
    from node_helpers import SUMMARY_RE
    from sensor_msgs.msg import JointState

    from soft_gripper.core.equilibrium import EquilibriumSolver
    from soft_gripper.io.scene_files import load_scene

    seq_file = tmp_path / 'two_motions.yaml'
    # motion 1 also covers the new sequencer discovering the new plant, which can take
    # seconds on a loaded machine (not asserted)
    seq_file.write_text(
        'name: swap\nhold_s: 1.0\nmotions_deg:\n  - {deg: [6, 6], hold_s: 5.0}\n'
        '  - [20, -10]\n  - [-2, 13]\n'
    )
    wall = ('--ros-args', '-p', 'use_sim_time:=false')
    pid = ros_processes.start('pid_controller', *wall)
    pred = ros_processes.start('pose_predictor', *wall)
    js = ros_node.subscribe('/joint_states', JointState, deep_qos())
    poses = ros_node.subscribe('/object_pose/predicted', PoseStamped, deep_qos())
    scene = load_scene()
    solver = EquilibriumSolver(params=scene.gripper, effects=scene.effects, kappa=scene.kappa())
    park = matched_publisher(ros_node, '/pid_controller/reference')
    for name, params in SWAP_PLANTS.items():
        # the controller keeps its last reference ([-2, 13] deg after a sequence) and drives
        # a new plant, which starts at 0, towards it at once: parked at the sequence's first
        # set-point before the plant comes up, as a user would, the new plant does not race
        # the sequencer (once, the unloaded emulated drive overshot its 40 deg travel limit
        # in the 0.7 s before the sequencer's first reference, and the driver stopped it)
        park.publish(reference_msg(*deg(6, 6)))
        ros_node.spin_for(0.5)
        if name == 'cia402_driver':
            emu, pty = start_emulator(ros_processes)
            plant = start_driver(ros_processes, pty)
        else:
            plant = ros_processes.start(name, *ros_args(**params))
            ros_processes.wait_for_log(plant, rf'\]: {name}: ')
        js.clear()
        poses.clear()
        seq = ros_processes.start('grasp_sequencer', *wall, '-p', f'sequence:={seq_file}')
        ros_node.wait_for(lambda: not seq.running(), timeout=90, what=f'the sequence on {name}')
        assert ros_processes.wait_for_exit(seq, 5) == 0, seq.describe()
        summary = SUMMARY_RE.findall(seq.stdout())
        assert len(summary) == 3, seq.stdout()
        # the fingertip load leaves the paper's proportional offset (< 1.5°, README) on the
        # simulator; the unloaded motors reach the set-points
        tol = 1.5 if name == 'gripper_sim' else 0.1
        for row in summary[1:]:
            assert abs(float(row[5])) < tol and abs(float(row[6])) < tol, (name, row)
        # the predictor answered this plant's joint states, with the core's equilibrium
        # (the first solve compiles the predictor's kernels: allow for a loaded machine)
        ros_node.wait_for(lambda: len(poses) > 10, timeout=120, what=f'predictions on {name}')
        p, state = prediction_and_its_state(ros_node, poses, js)
        q = state.position
        np.testing.assert_allclose(planar(p), solver.solve(*q).pose, atol=1e-9)
        ros_processes.kill(plant, signal.SIGINT)
        assert ros_processes.wait_for_exit(plant, 20) == 0, plant.describe()
        if name == 'cia402_driver':
            assert 'left_finger_joint (node 2): disabled, Switch on disabled' in plant.output()
    assert pid.running() and pred.running()
