"""The closed loop over ROS never faults from scheduling (synchronous pacing), saturates
its torques, republishes a refused answer at once, stops cleanly on a fault, and comes
back from ~/reset without a new fault or a stale command."""

from __future__ import annotations

import dataclasses
import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from node_helpers import (
    SUMMARY_RE,
    SecondReader,
    deep_qos,
    deg,
    matched_publisher,
    motion_starts,
    planar,
    reference_msg,
    ros_args,
    stamp_s,
    start_sim,
    union_of_readers,
)

pytestmark = pytest.mark.ros

SYNC = ('--ros-args', '-p', 'pacing:=synchronous')

#: Motion ends of the node loop against the offline run of the same sampled loop
#: (core.hardware.sampled_loop: same plant, same 1 ms zero-order hold, same PID law and
#: sample time). What may differ is only *when* the sequencer's reference change reaches
#: the controller: it polls the simulated clock every 2 ms of wall time, so a switch can
#: land up to a few periods after its scheduled time. A transient shifted by δ has decayed
#: by the motion's end (1 s ≫ K_D/K_P ≈ 47 ms), and the integral differs by K_I·e·δ
#: (≈ 0.1 · 0.02 · 0.005 = 1e-5 N·m, i.e. ~3e-8 rad over K_P). 1e-3 deg and 1e-3 mm are
#: ~100 times above that and ~1e4 times below the poses' own changes between motions, so a
#: physics fault, a lost period or a doubled step (1 ms of a moving finger) fails it.
END_TOL_DEG, END_TOL_MM = 1e-3, 1e-3
#: Motion 7 lies beyond the fold (no stable grasp): the object creeps, so its end state
#: moves with the switching time; compared with a tolerance 100 times wider.
BEYOND_FOLD = 7


def _burners(n=2, seconds=240):
    """CPU-bound processes loading the machine; each ends itself after ``seconds``."""
    code = (
        'import time\nend = time.monotonic() + %d\nwhile time.monotonic() < end:\n'
        '    sum(i * i for i in range(1000))\n' % seconds
    )
    return [subprocess.Popen([sys.executable, '-c', code]) for _ in range(n)]


def _offline_table2(initial_state):
    from soft_gripper.core.hardware import SimulatedGripper, sampled_loop
    from soft_gripper.core.params import PidGains
    from soft_gripper.core.pid import Pid
    from soft_gripper.io.scene_files import load_scene

    scene = load_scene('table2')
    g = dataclasses.replace(scene.gripper, I_f=scene.gripper.I_f + 0.05)  # actuator_inertia
    scene = dataclasses.replace(scene, gripper=g, initial_grasp=initial_state)
    refs = [(float(t), mo.theta_d) for t, mo in zip(scene.motion_starts(), scene.motions)]
    return sampled_loop(
        SimulatedGripper(scene),
        Pid(PidGains(u_clamp=500.0, antiwindup=True)),
        refs,
        scene.duration_s,
    )


def _diag(values, key, default=''):
    return values.get(key, default)


def _latest_stamp(raw, cls):
    from rclpy.serialization import deserialize_message

    return stamp_s(deserialize_message(raw[-1], cls)) if raw else -math.inf


def test_table2_synchronous_under_cpu_load_never_faults_and_matches_offline(
    ros_processes, ros_node, tmp_path
):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from soft_gripper.nodes.messages import diagnostic_values

    burners = _burners()
    try:
        # raw (undecoded) takes: the test node must keep up with 2 kHz of messages on a
        # machine that the test itself loads. Deep keep-last, not keep-all: a keep-all
        # reader stalled at ~1.4 s of the 8 s under this load (rmw_fastrtps, twice); a
        # sample the test still loses is counted below and reported as the test's loss
        raw_js, raw_truth = [], []
        ros_node.node.create_subscription(
            JointState, '/joint_states', raw_js.append, deep_qos(), raw=True
        )
        ros_node.node.create_subscription(
            PoseStamped, '/object_pose/simulated', raw_truth.append, deep_qos(), raw=True
        )
        diags = ros_node.subscribe('/diagnostics', DiagnosticArray, deep_qos())
        # the user's command lines: no use_sim_time anywhere
        sim = ros_processes.start('gripper_sim', *SYNC, '-p', 'initial_state:=scene')
        ros_processes.wait_for_log(sim, r'\]: gripper_sim: ', timeout=60)
        # a second, independent reader of the same two topics in a process of its own
        # (the product's recorder): a step the test's own reader misses (its process is
        # the one the burners and its own bookkeeping starve) is then told apart from a
        # step nobody received
        recorder = SecondReader(
            ros_processes, tmp_path, ['/joint_states', '/object_pose/simulated']
        )
        ros_processes.start('pid_controller')
        pred = ros_processes.start('pose_predictor')
        ros_processes.wait_for_log(pred, r'pose_predictor: ready', timeout=60)
        seq = ros_processes.start('grasp_sequencer')
        ros_node.wait_for(
            lambda: not seq.running(),
            timeout=240,
            what='the sequencer to play Table II under load and exit',
        )
        assert ros_processes.wait_for_exit(seq, 5) == 0, seq.describe()
    finally:
        for b in burners:
            b.kill()
            b.wait()
    # the test's own readers may lag behind the loop on the loaded machine: take until
    # they hold the last motion's end, and if they cannot, say that the test fell behind
    # rather than report a missing state
    starts = motion_starts(seq.stdout())
    assert [k for k, _, _ in starts] == list(range(1, 9))
    t_last = round(starts[-1][1] + 1.0 - 0.001, 6)
    try:
        ros_node.wait_for(
            lambda: (
                min(_latest_stamp(raw_js, JointState), _latest_stamp(raw_truth, PoseStamped))
                >= t_last - 1e-9
            ),
            timeout=120,
            what='the test to take the states up to the last end',
        )
    except AssertionError as e:  # the recorder's bag may still hold them: counted below
        print(
            f"the test's own subscriptions fell behind: up to t = "
            f"{_latest_stamp(raw_js, JointState)} s (/joint_states) and "
            f"{_latest_stamp(raw_truth, PoseStamped)} s (/object_pose/simulated) of "
            f"{t_last} s taken; {e}"
        )
    theirs = recorder.stop()
    assert 'left its validity' not in sim.output(), sim.describe()
    loop = [diagnostic_values(d) for d in diags if d.status[0].name == 'gripper_sim: loop']
    assert loop and all(_diag(v, 'faulted') == '' for v in loop), loop[-1]
    rtf = [float(v['real_time_factor']) for v in loop if float(v['steps']) > 0]
    print(
        f'achieved real-time factor under two CPU burners: median {np.median(rtf):.3f}, '
        f'min {min(rtf):.3f}, max {max(rtf):.3f} (target 1.0)'
    )
    assert 'simulated time' in seq.output()  # it followed /clock by itself
    assert len(SUMMARY_RE.findall(seq.stdout())) == 8

    js = [deserialize_message(b, JointState) for b in raw_js]
    truth = [deserialize_message(b, PoseStamped) for b in raw_truth]
    t_off, q_off, p_off, fault = _offline_table2(None)
    assert fault is None, fault
    # Every step publishes its joint state and pose (gripper_sim._publish_state) before the
    # controller can answer it, and synchronous pacing steps only on an answer: a step the
    # product lost would have stalled or faulted the loop (checked above). Two readers took
    # the stream: the test's own subscriptions and bag_recorder in its own process. A step
    # one of them missed and the other has was published and lost by that reader: the
    # test's own misses are counted and reported, and the comparison runs on the union. A
    # step neither has is what fails here (it once showed as a KeyError on the poses).
    mine = {
        '/joint_states': {round(stamp_s(x), 6): x for x in js},
        '/object_pose/simulated': {round(stamp_s(x), 6): x for x in truth},
    }
    union = {}
    for topic, cls in (('/joint_states', JointState), ('/object_pose/simulated', PoseStamped)):
        union[topic], line = union_of_readers(mine[topic], theirs[topic], cls, t_last, topic)
        print(line)
    t_js = np.array(sorted(union['/joint_states']))
    q_js = np.array([union['/joint_states'][t].position for t in t_js])
    poses = {t: planar(x) for t, x in union['/object_pose/simulated'].items()}
    for k, t0, _ in starts:
        t_end = round(t0 + 1.0 - 0.001, 6)  # the motion's last state
        i = int(np.argmin(np.abs(t_js - t_end)))
        assert abs(t_js[i] - t_end) < 1e-9, f'motion {k}: no joint state at {t_end} s'
        j = int(round(t_end / 0.001))
        scale = 100.0 if k == BEYOND_FOLD else 1.0
        dq = np.degrees(q_js[i] - q_off[j])
        assert np.max(np.abs(dq)) < END_TOL_DEG * scale, f'motion {k}: joints off by {dq} deg'
        assert t_end in poses, f'motion {k}: no pose at {t_end} s (after the last received)'
        dp = poses[t_end] - p_off[j]
        assert (
            np.max(np.abs(dp[:2])) * 1e3 < END_TOL_MM * scale
            and abs(math.degrees(dp[2])) < END_TOL_DEG * scale
        ), f'motion {k}: pose off by {dp}'


def test_pid_saturates_with_antiwindup_and_the_sim_clamps(ros_processes, ros_node):
    """A reference far from the state: the PID's output stays at u_clamp and its integral
    does not grow while clamped; without anti-windup it does (the test can fail)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from soft_gripper.nodes.messages import arrays_to_joint_state, diagnostic_values

    gains = {
        'gains.right_finger_joint.u_clamp': 20.0,
        'gains.left_finger_joint.u_clamp': 20.0,
        'gains.left_finger_joint.antiwindup': False,
    }
    ros_processes.start('pid_controller', *ros_args(**gains))
    cmds = ros_node.subscribe('/effort_controller/commands', Float64MultiArray, deep_qos())
    diags = ros_node.subscribe('/diagnostics', DiagnosticArray)
    js = ros_node.publisher('/joint_states', JointState, deep_qos())
    ref = ros_node.publisher('/pid_controller/reference', Float64MultiArray)
    ros_node.wait_for_subscribers(ref, 1)
    ros_node.wait_for_subscribers(js, 1)
    ros_node.wait_for(
        lambda: (
            ref.publish(reference_msg(*deg(25, 25)))
            or ros_node.node.count_subscribers('/pid_controller/reference')
        ),
        what='the reference to be taken',
    )
    ros_node.spin_for(0.3)
    # 1 s of states at 1 ms, 25 deg below the reference: K_P e = 131 N·m >> 20 N·m
    for k in range(1000):  # one state, one answer (as the synchronous simulator does)
        js.publish(
            arrays_to_joint_state(
                k * 1e-3,
                ['right_finger_joint', 'left_finger_joint'],
                [0.0, 0.0],
                [0.0, 0.0],
                [0.0, 0.0],
            )
        )
        ros_node.wait_for(lambda: len(cmds) > k, what=f'the answer to state {k}')
    u = np.array([c.data for c in cmds])
    np.testing.assert_array_equal(u, 20.0)  # clamped, every answer
    ros_node.wait_for(
        lambda: any(
            'integral' in diagnostic_values(d)
            and float(diagnostic_values(d)['answered_total']) >= len(cmds)
            for d in diags
        ),
        what='diagnostics after the answers',
    )
    last = [diagnostic_values(d) for d in diags][-1]
    z = np.array(last['integral'].strip('[]').split(), float)
    assert z[0] == 0.0, last  # anti-windup: frozen at zero
    # without anti-windup the integral of e = -25 deg over ~1 s: -0.436 rad·s
    assert z[1] == pytest.approx(-math.radians(25) * 1.0, rel=0.01), last


def test_refused_answer_is_offered_again_at_once_then_a_good_one_steps(ros_processes, ros_node):
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    sim = ros_processes.start(
        'gripper_sim', '--ros-args', '-p', 'pacing:=lockstep', '-p', 'answer_timeout_s:=30.0'
    )
    ros_processes.wait_for_log(sim, r'\]: gripper_sim: ')
    js = ros_node.subscribe('/joint_states', JointState, deep_qos())
    cmd = ros_node.publisher('/effort_controller/commands', Float64MultiArray)
    ros_node.wait_for_subscribers(cmd, 1)
    ros_node.wait_for(lambda: js, what='the first offered state')
    cmd.publish(Float64MultiArray(data=[0.0, 0.0]))  # one good answer: t = 1 ms
    ros_node.wait_for(lambda: stamp_s(js[-1]) == pytest.approx(1e-3), what='t = 1 ms')
    n = len(js)
    t_sent = time.monotonic()
    cmd.publish(Float64MultiArray(data=[math.nan, 0.0]))
    ros_node.wait_for(lambda: len(js) > n, timeout=5, what='the state offered again')
    assert time.monotonic() - t_sent < 2.0  # at once, not after answer_timeout_s
    assert stamp_s(js[-1]) == pytest.approx(1e-3)  # the same state: time did not advance
    assert 'offering the state again' in sim.output() or ros_processes.wait_for_log(
        sim, 'offering the state again', timeout=5
    )
    cmd.publish(Float64MultiArray(data=[0.0, 0.0]))
    ros_node.wait_for(lambda: stamp_s(js[-1]) == pytest.approx(2e-3), what='t = 2 ms')


def test_fault_publishes_zero_velocity_and_effort_and_says_so(ros_processes, ros_node):
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from soft_gripper.nodes.messages import diagnostic_values

    # on_grasp_loss: stop -- the default, release, lets the object fall and runs on
    sim, js = start_sim(
        ros_processes, ros_node, pacing='lockstep', diagnostics_period_s=0.2, on_grasp_loss='stop'
    )
    diags = ros_node.subscribe('/diagnostics', DiagnosticArray, deep_qos())
    cmd = matched_publisher(ros_node, '/effort_controller/commands')
    ros_node.wait_for(lambda: js, what='the first offered state')
    # open both fingers hard: the object is let go (contact lost) within a few periods
    answered = []

    def answer(msg):
        answered.append(msg)
        cmd.publish(Float64MultiArray(data=[-400.0, -400.0]))

    ros_node.node.create_subscription(JointState, '/joint_states', answer, deep_qos())
    cmd.publish(Float64MultiArray(data=[-400.0, -400.0]))
    ros_node.wait_for(lambda: 'left its validity' in sim.output(), timeout=30, what='the fault')
    ros_node.wait_for(
        lambda: any(diagnostic_values(d).get('faulted') for d in diags),
        what='/diagnostics to report the fault',
    )
    d = next(d for d in diags if diagnostic_values(d).get('faulted'))
    assert d.status[0].level == bytes([2]) and 'zero velocity' in d.status[0].message
    moving = [s for s in js if max(abs(v) for v in s.velocity) > 1.0]
    assert moving, 'the fingers never moved before the fault'
    n = len(js)
    ros_node.wait_for(lambda: len(js) > n, timeout=5, what='the stopped plant to be shown')
    last = js[-1]
    assert list(last.velocity) == [0.0, 0.0] and list(last.effort) == [0.0, 0.0]
    frozen = stamp_s(last)
    ros_node.spin_for(0.5)
    assert stamp_s(js[-1]) == frozen, 'time advanced after the fault'


@pytest.mark.parametrize('pacing', ['synchronous', 'free_run'])
def test_reset_under_a_held_reference_keeps_the_grasp_and_the_loop_runs(
    ros_processes, ros_node, pacing
):
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from std_srvs.srv import Trigger

    from soft_gripper.nodes.messages import diagnostic_values

    args = ['--ros-args', '-p', f'pacing:={pacing}', '-p', 'diagnostics_period_s:=0.2']
    if pacing == 'free_run':  # a shared CI machine: late ticks are overruns, not faults
        args += ['-p', 'torque_timeout_s:=2.0']
    sim = ros_processes.start('gripper_sim', *args)
    pid = ros_processes.start('pid_controller', '--ros-args', '-p', 'joint_state_timeout_s:=2.0')
    js = ros_node.subscribe('/joint_states', JointState, deep_qos())
    diags = ros_node.subscribe('/diagnostics', DiagnosticArray, deep_qos())
    ref = ros_node.publisher('/pid_controller/reference', Float64MultiArray)
    ros_node.wait_for_subscribers(ref, 1)
    ros_processes.wait_for_log(sim, r'\]: gripper_sim: ')
    ros_node.node.create_timer(0.2, lambda: ref.publish(reference_msg(*deg(20, -10))))
    ros_node.wait_for(
        lambda: js and np.degrees(js[-1].position[1]) < -9.0,
        timeout=60,
        what='the grasp at (20, -10) deg',
    )
    ros_node.spin_for(0.5)
    for _ in range(2):
        res = ros_node.call_service(Trigger, '/gripper_sim/reset')
        assert res.success, res.message
        ros_processes.wait_for_log(pid, r'integral and cached command cleared', timeout=10)
        n = len(js)
        ros_node.wait_for(
            lambda: len(js) > n + 10 and np.degrees(js[-1].position[1]) < -9.0,
            timeout=60,
            what='the loop back at (20, -10) deg after the reset',
        )
    assert 'left its validity' not in sim.output(), sim.describe()
    ros_node.spin_for(0.5)
    assert all(diagnostic_values(d).get('faulted', '') == '' for d in diags)


def test_a_reset_never_brings_back_the_stale_cached_command(ros_processes, ros_node):
    """The PID caches its answer to a state offered again; a different state with the same
    stamp (a plant reset), or its own ~/reset, must be answered afresh: with the integral
    built up before, the fresh answer differs from the cached one, so a reset that kept
    the cache or the integral fails here."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from std_srvs.srv import Trigger

    from soft_gripper.nodes.messages import arrays_to_joint_state

    names = ['right_finger_joint', 'left_finger_joint']
    # K_I large enough that the integral of a few samples shows in the torque
    kp, ki, kd, nominal_dt, step = 300.0, 100.0, 14.0, 0.001, 0.04
    params = {
        'gains.right_finger_joint.i': ki,
        'gains.left_finger_joint.i': ki,
        'nominal_dt_s': nominal_dt,
    }
    ros_processes.start('pid_controller', *ros_args(**params))
    cmds = ros_node.subscribe('/effort_controller/commands', Float64MultiArray, deep_qos())
    js = ros_node.publisher('/joint_states', JointState, deep_qos())
    ref = ros_node.publisher('/pid_controller/reference', Float64MultiArray)
    ros_node.wait_for_subscribers(js, 1)
    ros_node.wait_for_subscribers(ref, 1)
    ros_node.wait_for(
        lambda: ros_node.node.count_publishers('/effort_controller/commands'), what='the controller'
    )
    ref.publish(reference_msg(0.0, 0.0))
    ros_node.spin_for(0.3)

    def answer_to(q, qd, t):
        n = len(cmds)
        js.publish(arrays_to_joint_state(t, names, q, qd, [0.0, 0.0]))
        ros_node.wait_for(lambda: len(cmds) > n, what='an answer')
        return np.array(cmds[-1].data)

    def law(e, rate, z):
        # u = -K_P e - K_D θ̇ - K_I z (no saturation here: |u| < 50 N·m), independently
        return -kp * np.asarray(e) - kd * np.asarray(rate) - ki * np.asarray(z)

    e, still = np.array([0.1, -0.1]), [0.0, 0.0]
    # build up an integral: backward Euler, z_n = e (nominal_dt + n step)
    for n in range(5):
        u = answer_to(e, still, n * step)
        np.testing.assert_allclose(u, law(e, still, e * (nominal_dt + n * step)), rtol=1e-9)
    cached = u
    assert np.all(np.abs(cached - law(e, still, e * nominal_dt)) > 1.0)  # the integral shows
    np.testing.assert_allclose(answer_to(e, still, 4 * step), cached)  # offered again
    # same stamp, another state (a plant reset): integral restarted from this sample
    moving = [1.0, 0.0]
    np.testing.assert_allclose(
        answer_to(e, moving, 4 * step), law(e, moving, e * nominal_dt), rtol=1e-9
    )
    for n in range(5, 8):  # build it up again
        u = answer_to(e, still, n * step)
    np.testing.assert_allclose(u, law(e, still, e * (nominal_dt + 3 * step)), rtol=1e-9)
    res = ros_node.call_service(Trigger, '/pid_controller/reset')
    assert res.success and 'cleared' in res.message
    # the very state last answered, offered after ~/reset: computed afresh from a zero
    # integral, not the cached command
    fresh = answer_to(e, still, 7 * step)
    np.testing.assert_allclose(fresh, law(e, still, e * nominal_dt), rtol=1e-9)
    assert np.all(np.abs(fresh - u) > 1.0)


def test_transport_delay_is_exact_and_reproduces_the_offline_margin(ros_processes, ros_node):
    """transport_delay_periods = 5 on the step to (20, -10) deg from the held start: the
    node loop leaves the model's validity at the very period the offline sampled loop does
    (core.hardware.sampled_loop, same delay line), which a delay that were not exactly k
    periods could not reproduce; k = 4 holds (docs/performance.md, "Delay margin")."""
    import re

    from soft_gripper.core.hardware import SimulatedGripper, sampled_loop
    from soft_gripper.core.params import PidGains
    from soft_gripper.core.pid import Pid
    from soft_gripper.io.scene_files import load_scene

    scene = load_scene('table2')
    g = dataclasses.replace(scene.gripper, I_f=scene.gripper.I_f + 0.05)
    scene = dataclasses.replace(scene, gripper=g, initial_grasp=tuple(deg(6, 6)))
    step = [(0.0, tuple(deg(20, -10)))]
    *_, fault = sampled_loop(
        SimulatedGripper(scene),
        Pid(PidGains(u_clamp=500.0, antiwindup=True)),
        step,
        1.0,
        delay_periods=5,
    )
    assert fault is not None
    sim = ros_processes.start(
        'gripper_sim',
        *ros_args(pacing='lockstep', transport_delay_periods=5, on_grasp_loss='stop'),
    )
    reference = f'[{deg(20, -10)[0]!r}, {deg(20, -10)[1]!r}]'
    ros_processes.start(
        'pid_controller', *ros_args(wait_for_reference=False, initial_reference=reference)
    )
    ros_node.wait_for(
        lambda: 'left its validity' in sim.output(), timeout=60, what='the delayed loop to fault'
    )
    t_node = float(
        re.search(r'left its validity at t = [0-9.]+ s: t = ([0-9.]+) s', sim.output()).group(1)
    )
    assert t_node == pytest.approx(fault.time_s, abs=1e-9), (t_node, fault)
    assert fault.quantity in sim.output() or 'arccos' in sim.output()


def test_ctrl_c_mid_loop_ends_every_node_cleanly(ros_processes, ros_node):
    """SIGINT to a loop that is always inside a callback (lockstep: as fast as possible) ends
    the spin between two callbacks: exit 0, and no traceback or FATAL line -- before, rclpy
    shut the context down under a publishing callback and the executor logged the error."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    js = ros_node.subscribe('/joint_states', JointState, deep_qos(), raw=True)
    ref = ros_node.publisher('/pid_controller/reference', Float64MultiArray)
    ros_node.node.create_timer(0.2, lambda: ref.publish(reference_msg(*deg(20, -10))))
    for _ in range(3):
        sim = ros_processes.start('gripper_sim', '--ros-args', '-p', 'pacing:=lockstep')
        pid = ros_processes.start('pid_controller')
        js.clear()
        ros_node.wait_for(lambda: len(js) > 500, timeout=60, what='the loop running')
        for p in (sim, pid):  # at once: the other keeps calling back meanwhile
            ros_processes.kill(p, signal.SIGINT)
        for p in (sim, pid):
            assert ros_processes.wait_for_exit(p, 20) == 0, p.describe()
            text = p.output()
            for bad in ('Traceback', 'FATAL', 'Exception in'):
                assert bad not in text, p.describe()
