"""gripper_sim with on_grasp_loss: release (the default): a reference that opens the grasp drops
the object, the loop runs on; ~/reset brings the held grasp back (issue 21).

The real executables over DDS (gripper_sim in lockstep on simulated time, pid_controller).
Expected values: the reference itself (the unloaded fingers reach it: K_I integrates the
error away), the floor height of the scene (docs: 0.1 m below the object's start), zero
contact wrenches, the held start of the default initial state (6, 6) deg.
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
from node_helpers import deep_qos, deg, planar, reference_msg, stamp_s

pytestmark = pytest.mark.ros

LOCKSTEP = ('-p', 'pacing:=lockstep', '-p', 'use_sim_time:=true')
SIMTIME = ('--ros-args', '-p', 'use_sim_time:=true')


def _released(diags):
    return [
        d.status[0]
        for d in diags
        if d.status and d.status[0].level == bytes([1]) and 'object released' in d.status[0].message
    ]


class _AfterReset:
    """The part of a take (a list the test's subscription appends to) received after a
    ``~/reset``: from the first message whose stamp went back.

    Scans only what arrived since the last call. A reader may lose messages but not reorder
    them, so the first stamp lower than its predecessor is from after the reset, whichever
    ones were lost (before, a wait for "a stamp below 0.5 s" missed the reset when the
    test's take lost the first states after it).
    """

    def __init__(self, take):
        self.take, self.k = take, len(take)
        self.prev = stamp_s(take[-1]) if take else float('inf')
        self.start = None

    def __call__(self) -> bool:
        while self.start is None and self.k < len(self.take):
            t = stamp_s(self.take[self.k])
            if t < self.prev:
                self.start = self.k
            self.prev, self.k = t, self.k + 1
        return self.start is not None

    def msgs(self):
        return self.take[self.start :] if self.start is not None else []


def _values(status):
    """``{key: value-string}`` of one DiagnosticStatus."""
    return {kv.key: kv.value for kv in status.values}


def _latest_qos():
    """Reliable, keep the last message only: a take that holds the newest state whenever the
    test looks, however far its intake lags behind the loop."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)


def _sim_loop_status(diags):
    return [d.status[0] for d in diags if d.status and d.status[0].name == 'gripper_sim: loop']


def test_an_opening_reference_drops_the_object_and_reset_holds_it_again(ros_processes, ros_node):
    _drop_and_reset(ros_processes, ros_node, LOCKSTEP, SIMTIME)


def test_the_drop_and_reset_under_two_cpu_burners_as_a_user_starts_the_nodes(
    ros_processes, ros_node
):
    """The same with the user's command lines (synchronous pacing at real time, no
    use_sim_time) beside test_loop's two CPU burners.

    The test's own takes are latest-only (it acts on the current state); a deep take of
    /joint_states, read only once the loop has stopped, counts what the test itself lost,
    apart from the product: gripper_sim steps only on an answered state and publishes each
    state before its answer, and its own counters (faults, refused commands, unanswered
    states) say whether it lost any.
    """
    from node_helpers import missing_steps
    from sensor_msgs.msg import JointState
    from test_loop import _burners

    every = ros_node.subscribe('/joint_states', JointState, deep_qos(), raw=True)
    burners = _burners(seconds=300)
    try:
        sim, pid, diags = _drop_and_reset(ros_processes, ros_node, (), ())
    finally:
        for b in burners:
            b.kill()
            b.wait()
    # stop the loop (no answers, no steps), then let the deep take drain
    assert ros_processes.stop(pid) == 0, pid.describe()
    status = _sim_loop_status(diags)
    n = len(status)
    ros_node.wait_for(
        lambda: len(_sim_loop_status(diags)) > n + 1,
        timeout=60,
        what='statuses of the stopped loop',
    )
    last = _values(_sim_loop_status(diags)[-1])
    t_last = float(last['sim_time_s'])
    ros_node.wait_for(
        lambda: every and abs(stamp_s(every[-1]) - t_last) < 1e-9,
        timeout=120,
        what=f'the deep take to reach the last state (t = {t_last} s after the reset)',
    )
    # the product: never faulted, refused or left a state unanswered into a step
    values = [_values(st) for st in _sim_loop_status(diags)]
    assert all(v['faulted'] == '' for v in values), values[-1]
    assert last['dropped_commands_total'] == '0', last
    # the test: the steps after the reset missing from its own deep take (its reader's
    # history overwritten while its intake lagged) -- reported, not the product's loss
    after = _AfterReset(every)
    after.k, after.prev = 0, float('inf')
    assert after(), 'the deep take holds no state from after the reset'
    lost = missing_steps([stamp_s(x) for x in after.msgs()], t_last)
    print(
        f'under two CPU burners: the product stepped to t = {t_last} s after the reset '
        f"without a fault or a refused command ({last['answer_timeouts_total']} answer "
        f"timeouts, each offered again); the test's own deep take missed {len(lost)} of "
        f'its steps (a test-side loss)'
    )


def _drop_and_reset(ros_processes, ros_node, sim_args, controller_args):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from std_srvs.srv import Trigger

    from soft_gripper.core.validity import DEFAULT_FLOOR_DROP_M
    from soft_gripper.io.scene_files import load_scene

    floor = load_scene('table2').initial_pose[1] - DEFAULT_FLOOR_DROP_M
    sim = ros_processes.start(
        'gripper_sim', '--ros-args', *sim_args, '-p', 'diagnostics_period_s:=0.2'
    )
    pid = ros_processes.start('pid_controller', *controller_args)
    # The test acts on the loop's current state: latest-only takes of the 1 kHz topics. With
    # deep ones its intake (one callback per spin of a Python executor) fell ever further
    # behind the loop on a loaded machine -- at 0.65 s of simulated time while the loop was at
    # 3.4 s, measured under the two burners -- and every wait on "the latest state" then
    # timed out: the cause of this test's failures under load
    js = ros_node.subscribe('/joint_states', JointState, _latest_qos(), raw=True)
    truth = ros_node.subscribe('/object_pose/simulated', PoseStamped, _latest_qos(), raw=True)
    wrench = ros_node.subscribe('/fingertip/left/wrench', WrenchStamped, _latest_qos())
    diags = ros_node.subscribe('/diagnostics', DiagnosticArray, deep_qos())
    ref = ros_node.publisher('/pid_controller/reference', Float64MultiArray)
    ros_node.wait_for_subscribers(ref, 1)
    target = [deg(6, 6)]
    ros_node.node.create_timer(0.1, lambda: ref.publish(reference_msg(*target[0])))
    # both takes: the pose reader may lag behind the joint-state reader
    ros_node.wait_for(
        lambda: js and truth and min(stamp_s(js[-1]), stamp_s(truth[-1])) > 0.2,
        timeout=60,
        what='0.2 s held',
    )
    assert 0.06 < planar(truth[-1])[1] < 0.08

    target[0] = deg(-5, -5)  # open the fingers: the pads let go
    ros_node.wait_for(
        lambda: re.search(
            r'object released at t = [0-9.]+ s: \w+ pad contact '
            r'opened',
            sim.output(),
        ),
        timeout=60,
        what='gripper_sim to log the release',
    )
    ros_node.wait_for(
        lambda: abs(planar(truth[-1])[1] - floor) < 1e-9, timeout=60, what='the object on the floor'
    )
    ros_node.wait_for(
        lambda: np.allclose(js[-1].position, deg(-5, -5), atol=np.radians(0.1)),
        timeout=60,
        what='the fingers at the reference without the object',
    )
    t_now = stamp_s(js[-1])
    ros_node.wait_for(
        lambda: stamp_s(js[-1]) > t_now + 0.1,
        timeout=30,
        what='the loop to run on (no fault, time advances)',
    )
    assert 'left its validity' not in sim.output(), sim.describe()
    ros_node.wait_for(
        lambda: any('on the floor' in s.message for s in _released(diags)),
        timeout=30,
        what='a WARN on /diagnostics: released, on the floor',
    )
    msg = _released(diags)[-1].message
    assert 'pad contact opened' in msg and 'faulted' not in msg, msg
    ros_node.wait_for(
        lambda: wrench and stamp_s(wrench[-1]) > t_now, timeout=30, what='a wrench after the drop'
    )
    f = wrench[-1].wrench
    assert (f.force.x, f.force.y, f.torque.z) == (0.0, 0.0, 0.0)
    assert max(abs(v) for v in js[-1].velocity) < 0.1 and any(js[-1].effort)

    # ~/reset: the held start again, and the next reference is followed with the object.
    # The controller must hold that reference before the reset: one that reached it only
    # after (the test's timer publishes every 0.1 s of wall time) would leave the old
    # opening reference acting on the held start, and the object would fall again
    target[0] = deg(8, 8)
    ros_node.wait_for(
        lambda: min(js[-1].position) > 0.0,
        timeout=60,
        what='the bare fingers to move towards the next reference (the controller took it)',
    )
    after_js, after_truth = _AfterReset(js), _AfterReset(truth)
    res = ros_node.call_service(Trigger, '/gripper_sim/reset')
    assert res.success
    ros_processes.wait_for_log(pid, r'reference kept at \[8\.0, 8\.0\] deg', timeout=30)
    ros_node.wait_for(
        lambda: after_js() and after_truth(),
        timeout=60,
        what='states from after the reset on both takes (time went back)',
    )
    ros_node.wait_for(
        lambda: min(stamp_s(js[-1]), stamp_s(truth[-1])) > 0.5,
        timeout=60,
        what='0.5 s after reset',
    )
    assert np.allclose(js[-1].position, deg(8, 8), atol=np.radians(2.0))
    ys = [planar(p)[1] for p in after_truth.msgs()]
    assert 0.06 < min(ys) and max(ys) < 0.08, (min(ys), max(ys))  # held, never fallen
    # gripper_sim's own status (the controller publishes on /diagnostics too): held, ok;
    # every status from before the reset was a WARN (released)
    n = len(_sim_loop_status(diags))
    ros_node.wait_for(
        lambda: any(st.level == bytes([0]) for st in _sim_loop_status(diags)[n:]),
        timeout=30,
        what='/diagnostics ok after the reset',
    )
    return sim, pid, diags


def test_friction_beyond_mu_drops_the_object_at_the_offline_loops_period(ros_processes, ros_node):
    """gripper_sim on friction_limit (mu = 0.2), the reference (10, 2) deg from t = 0: the
    object is released (slip) at the very period the offline sampled loop releases it
    (test_release: the first period whose friction demand exceeds mu), falls to the floor,
    and the unloaded fingers reach the reference; /diagnostics says why."""
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState

    from soft_gripper.core.hardware import SimulatedGripper, sampled_loop
    from soft_gripper.core.params import PidGains
    from soft_gripper.core.pid import Pid
    from soft_gripper.core.validity import DEFAULT_FLOOR_DROP_M, grasp_loss_cause
    from soft_gripper.io.scene_files import config_dir, load_scene

    path = config_dir() / 'scenes' / 'hard' / 'friction_limit.yaml'
    scene = load_scene(path)
    g = dataclasses.replace(scene.gripper, I_f=scene.gripper.I_f + 0.05)  # actuator_inertia
    offline = SimulatedGripper(
        dataclasses.replace(scene, gripper=g, initial_grasp=tuple(deg(6, 6))),
        on_grasp_loss='release',
    )
    ref = deg(10, 2)
    *_, fault = sampled_loop(
        offline, Pid(PidGains(u_clamp=500.0, antiwindup=True)), [(0, ref)], 0.1
    )
    assert fault is None and offline.release.quantity == 'friction'
    floor = scene.initial_pose[1] - DEFAULT_FLOOR_DROP_M

    js = ros_node.subscribe('/joint_states', JointState, deep_qos(), raw=True)
    truth = ros_node.subscribe('/object_pose/simulated', PoseStamped, deep_qos(), raw=True)
    diags = ros_node.subscribe('/diagnostics', DiagnosticArray, deep_qos())
    sim = ros_processes.start(
        'gripper_sim',
        '--ros-args',
        '-p',
        'pacing:=lockstep',
        '-p',
        f'scene:={path}',
        '-p',
        'diagnostics_period_s:=0.2',
    )
    ros_processes.start(
        'pid_controller',
        '--ros-args',
        '-p',
        'wait_for_reference:=false',
        '-p',
        f'initial_reference:=[{ref[0]!r}, {ref[1]!r}]',
    )
    found = ros_node.wait_for(
        lambda: re.search(r'object released at t = ([0-9.]+) s: (.*?);', sim.output()),
        timeout=60,
        what='gripper_sim to log the release',
    )
    # the log prints the time to 0.1 ms; the periods are 1 ms apart
    assert float(found.group(1)) == pytest.approx(offline.release.time_s, abs=1e-6), found.group(0)
    assert found.group(2) == grasp_loss_cause(offline.release), found.group(0)
    assert 'slipped' in found.group(2)
    ros_node.wait_for(
        lambda: truth and abs(planar(truth[-1])[1] - floor) < 1e-9,
        timeout=60,
        what='the object on the floor',
    )
    ros_node.wait_for(
        lambda: js and np.allclose(js[-1].position, ref, atol=np.radians(0.05)),
        timeout=60,
        what='the fingers at the reference without the object',
    )
    ros_node.wait_for(
        lambda: any(
            'slipped' in s.message and 'on the floor' in s.message for s in _released(diags)
        ),
        timeout=30,
        what='a WARN on /diagnostics: released by slip, on the floor',
    )
    assert 'left its validity' not in sim.output(), sim.describe()


RELEASED_SUMMARY_RE = re.compile(
    r'^summary motion (\d+)/\d+ desired_deg \S+ \S+ reached_deg (\S+) (\S+) error_deg \S+ \S+ '
    r'settle_s \S+(?: object_released_at_s (\S+))?$',
    re.MULTILINE,
)


def test_the_sequencer_marks_the_motions_after_a_drop_and_the_predictor_goes_on(
    ros_processes, ros_node, tmp_path
):
    from geometry_msgs.msg import PoseStamped

    seq_file = tmp_path / 'drop.yaml'
    seq_file.write_text(
        'name: drop\nhold_s: 1.0\nmotions_deg:\n  - [6, 6]\n  - [-5, -5]\n  - [4, 4]\n'
    )
    preds = ros_node.subscribe('/object_pose/predicted', PoseStamped, deep_qos())
    # synchronous pacing (the default) at real time: the sequencer sees the WARN in time
    sim = ros_processes.start('gripper_sim', '--ros-args', '-p', 'diagnostics_period_s:=0.1')
    procs = [
        sim,
        ros_processes.start('pid_controller', *SIMTIME),
        ros_processes.start('pose_predictor', *SIMTIME),
    ]
    for p in procs:
        ros_processes.wait_for_log(
            p, r'\]: (gripper_sim|pid_controller|pose_predictor): ', timeout=120
        )
    seq = ros_processes.start('grasp_sequencer', *SIMTIME, '-p', f'sequence:={seq_file}')
    ros_node.wait_for(lambda: not seq.running(), timeout=180, what='the sequence to end')
    assert ros_processes.wait_for_exit(seq, 5) == 0, seq.describe()
    rows = RELEASED_SUMMARY_RE.findall(seq.stdout())
    assert len(rows) == 3, seq.stdout()
    # motion 1 held; the object let go in motion 2, so motions 2 and 3 are marked
    assert rows[0][3] == '' and rows[1][3] and rows[2][3] == rows[1][3], seq.stdout()
    t_rel = float(rows[1][3])
    assert 1.0 < t_rel < 2.0, seq.stdout()
    # the unloaded fingers reach their references
    for row, want in zip(rows[1:], (-5.0, 4.0)):
        assert abs(float(row[1]) - want) < 0.1 and abs(float(row[2]) - want) < 0.1, row
    assert 'left its validity' not in sim.output(), sim.describe()
    # the predictor is open loop: it goes on predicting from the joint angles after the drop
    t_drop = max((stamp_s(p) for p in preds), default=0.0)
    assert t_drop > 2.5 and any(stamp_s(p) > 2.0 for p in preds)
