"""Table II end to end: gripper_sim (synchronous, the default), pid_controller,
pose_predictor and grasp_sequencer as four processes over DDS, started as a user types
them (no use_sim_time), from the paper's first contact."""

from __future__ import annotations

import math

import numpy as np
import pytest
from node_helpers import (
    JOINTS,
    SUMMARY_RE,
    SecondReader,
    by_stamp,
    deep_qos,
    motion_starts,
    planar,
    stamp_s,
    union_of_readers,
)

pytestmark = pytest.mark.ros

#: real-time factor 1: the predictor runs at its own rate (100 solves per wall second), so
#: the last 0.2 s of each motion carry ~20 predictions
SIM = ('--ros-args', '-p', 'initial_state:=scene')
SIMTIME = ()

#: Settling criterion of the issue: within 2 deg of the desired angles within 1 s
#: of simulated time (the paper's gains leave up to ~1.5 deg proportional offset),
#: and staying there for at least SETTLE_DWELL_S before the motion ends: without the
#: dwell, "the last sample outside the band" is always inside the 1 s window, and
#: ``t_settle < 1 s`` could never fail.  The joints settle on the time scale
#: K_D/K_P ~ 47 ms (docs/interfaces.md), so 0.2 s of dwell leaves 0.8 s to get there.
SETTLE_DEG, SETTLE_S, SETTLE_DWELL_S = 2.0, 1.0, 0.2

#: Predicted vs simulated pose after each settled motion. Both are the same static
#: equilibrium for the same joint angles (the settled grasp is static, and rolling
#: integrates exactly, docs/model.md M4'), so they differ only by what is still moving
#: at the end of the 1 s motion: the integral term creeps the joints by ~1e-4 deg/s
#: and the object follows through the viscous pads. Measured (lockstep, Table II):
#: at most 4e-5 mm and 1e-5 deg (motions 1-6, 8). The tolerance is 1e-3 mm / 1e-3 deg:
#: 25 times the measured gap, and still ~1e4 times below the poses' own changes
#: between motions (tens of mm and degrees), so a wrong branch, a wrong contact
#: constant or a sign error in the coupling (σ, which moves θ by degrees) fails it.
POSE_TOL_MM, POSE_TOL_DEG = 1e-3, 1e-3
#: Motion 7 (-15°, 25°) is beyond the fold of the branch of minima (docs/model.md §8).
BEYOND_FOLD = 7


def test_table2_end_to_end(ros_processes, ros_node, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState

    from soft_gripper.nodes.messages import diagnostic_values

    # raw takes: the test node keeps up with the 1 kHz topics on a loaded machine
    js = ros_node.subscribe('/joint_states', JointState, deep_qos(), raw=True)
    sim_pose = ros_node.subscribe('/object_pose/simulated', PoseStamped, deep_qos(), raw=True)
    pred_pose = ros_node.subscribe('/object_pose/predicted', PoseStamped, deep_qos())
    diags = ros_node.subscribe('/diagnostics', DiagnosticArray, deep_qos())

    sim = ros_processes.start('gripper_sim', *SIM)
    # bag_recorder beside the test's subscriptions: a joint state or pose the test's process
    # missed (it once held 598 of motion 6's 1000 states on a loaded host) is told apart
    # from one the simulator did not publish (node_helpers.SecondReader)
    recorder = SecondReader(ros_processes, tmp_path, ['/joint_states', '/object_pose/simulated'])
    pid = ros_processes.start('pid_controller', *SIMTIME)
    pred = ros_processes.start('pose_predictor', *SIMTIME)
    for p in (sim, pid, pred):
        ros_processes.wait_for_log(p, r'\]: (gripper_sim|pid_controller|pose_predictor): ')
    seq = ros_processes.start('grasp_sequencer', *SIMTIME)
    ros_node.wait_for(
        lambda: not seq.running(), timeout=280, what='the sequencer to play Table II and exit'
    )
    assert ros_processes.wait_for_exit(seq, 5) == 0, seq.describe()
    ros_node.spin_for(0.5)

    starts = motion_starts(seq.stdout())
    assert [k for k, _, _ in starts] == list(range(1, 9)), seq.stdout()
    summary = SUMMARY_RE.findall(seq.stdout())
    assert len(summary) == 8, seq.stdout()

    assert list(js[0].name) == JOINTS
    t_mine = np.array([stamp_s(x) for x in js])
    assert np.all(np.diff(t_mine) >= 0), 'joint states out of order'
    # every step of the run, from either reader (fails on a step neither received)
    theirs = recorder.stop()
    t_last = round(starts[-1][1] + 1.0 - 0.001, 6)
    states, line = union_of_readers(
        by_stamp(js), theirs['/joint_states'], JointState, t_last, '/joint_states'
    )
    print(line)
    sims, line = union_of_readers(
        by_stamp(sim_pose), theirs['/object_pose/simulated'], PoseStamped, t_last, 'poses'
    )
    print(line)
    t_js = np.array(sorted(states))
    q_js = np.array([states[t].position for t in t_js])
    preds = by_stamp(pred_pose)
    solver = [diagnostic_values(d) for d in diags if d.status[0].name == 'pose_predictor: solver']

    gaps = []
    for k, t0, des_deg in starts:
        t1 = t0 + 1.0
        des = np.radians(des_deg)
        window = (t_js >= t0) & (t_js < t1)
        assert window.sum() == 1000, f'motion {k}: {window.sum()} joint states of its 1000'
        err = np.degrees(np.abs(q_js[window] - des)).max(axis=1)
        bad = np.flatnonzero(err >= SETTLE_DEG)
        # settled from the first joint state after the last one outside the band
        t_w = t_js[window]
        t_settle = (
            (t_w[bad[-1] + 1] - t0)
            if bad.size and bad[-1] + 1 < t_w.size
            else (math.inf if bad.size else 0.0)
        )
        assert t_settle <= SETTLE_S - SETTLE_DWELL_S, (
            f'motion {k}: within {SETTLE_DEG} deg only from {t_settle:.3f} s, less than '
            f'{SETTLE_DWELL_S} s before the motion ends (final error {err[-1]:.3f} deg)'
        )
        # the sequencer's own summary agrees
        s = summary[k - 1]
        assert abs(float(s[5])) < SETTLE_DEG and abs(float(s[6])) < SETTLE_DEG, s

        # the last predicted pose of the motion's final 0.2 s, against the truth
        stamps = sorted(t for t in preds if t1 - 0.2 <= t < t1)
        if k == BEYOND_FOLD:
            assert not stamps, f'motion {k} is beyond the fold, yet a pose was predicted'
            continue
        assert stamps, (
            f'motion {k}: no predicted pose in its last 0.2 s (the test took {len(preds)} '
            f'predictions, the last at {max(preds, default=None)} s; the predictor\'s '
            f'diagnostics: {solver[-3:]})\n{pred.describe()}'
        )
        t = stamps[-1]
        # the simulated pose of that stamp (every step's pose is in the union)
        assert t in sims, f'no simulated pose at the prediction stamp {t}'
        d = planar(preds[t]) - planar(sims[t])
        gaps.append((k, d[0] * 1e3, d[1] * 1e3, math.degrees(d[2])))
    print('predicted - simulated (mm, mm, deg):', gaps)
    for k, dx, dy, dth in gaps:
        assert abs(dx) < POSE_TOL_MM and abs(dy) < POSE_TOL_MM and abs(dth) < POSE_TOL_DEG, (
            f'motion {k}: predicted - simulated = ({dx:.2e} mm, {dy:.2e} mm, {dth:.2e} deg)'
        )
    # and the predictor says why it published nothing in motion 7
    assert 'fold' in pred.output() or 'saddle' in pred.output(), pred.describe()
