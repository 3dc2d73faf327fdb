"""Recorded series from bags, and the identify command's answers to bad input.

Small bags written by :func:`soft_gripper.io.series.write_series` (the format of
``bag_recorder`` / ``ros2 bag record -s mcap``: rosbag2 metadata v9, one MCAP file),
read back by :func:`read_series` through rosbags -- or, for a file cut short, by a
linear scan.  The command's exit codes: 0 fitted, 1 a diagnosis, 2 bad input.
"""

from __future__ import annotations

import glob
import json
import math
import os

import numpy as np
import pytest
from deps import require

require('rosbags')
require('mcap')

from soft_gripper import cli  # noqa: E402
from soft_gripper.io import series as S  # noqa: E402

N = 400


def _channels(n=N):
    t = np.arange(n) * 1e-3
    pos = np.column_stack([np.full(n, 0.1), np.full(n, -0.05)])
    vel = np.zeros((n, 2))
    eff = np.column_stack([np.full(n, 2.5), np.full(n, 3.0)])
    pose = np.tile([0.001, 0.075, 0.01], (n, 1))
    return t, pos, vel, eff, pose


def _bag(path, **kw):
    t, pos, vel, eff, pose = _channels()
    args = dict(t_pose=t, pose=pose, command=eff)
    args.update(kw)
    S.write_series(path, t, pos, vel, eff, **args)
    return path


def test_round_trip_of_the_recorded_channels(tmp_path):
    t, pos, vel, eff, pose = _channels()
    s = S.read_series(_bag(tmp_path / 'b'))
    np.testing.assert_allclose(s.t, t, atol=1e-9)
    np.testing.assert_array_equal(s.position, pos)
    np.testing.assert_array_equal(s.effort, eff)
    np.testing.assert_array_equal(s.command, eff)
    np.testing.assert_allclose(s.pose, pose, atol=1e-15)
    assert s.skipped == {} and not s.truncated


def test_the_offline_record_bag_reads_with_the_simulated_pose(tmp_path):
    """A bag of ``soft-gripper record`` (io/offline_record.py) equals the run's samples."""
    import dataclasses

    from soft_gripper.core.simulation import simulate
    from soft_gripper.io.offline_record import record_offline
    from soft_gripper.io.scene_files import load_scene

    scene = load_scene()
    scene = dataclasses.replace(scene, motions=scene.motions[:1])
    r = simulate(scene)
    record_offline(scene, tmp_path / 'rec', result=r, predict_rate_hz=0, wrench_rate_hz=0)
    s = S.read_series(tmp_path / 'rec', pose_topic=S.SIMULATED_POSE_TOPIC)
    np.testing.assert_allclose(s.position[:, 0], r.column('theta1'))
    np.testing.assert_allclose(s.effort[:, 1], r.column('u2'))
    np.testing.assert_allclose(s.pose[:, 1], r.column('y'))


def test_missing_topic_names_it_and_lists_the_bags_topics(tmp_path, capsys):
    path = _bag(tmp_path / 'b', pose_topic=S.SIMULATED_POSE_TOPIC)
    with pytest.raises(S.SeriesError) as e:
        S.read_series(path)
    msg = str(e.value)
    assert '/object_pose/measured' in msg and '--pose-topic /object_pose/simulated' in msg
    assert '/joint_states (sensor_msgs/msg/JointState)' in msg
    assert cli.main(['identify', str(path), '--fit', 'E']) == 2
    assert 'no topic /object_pose/measured' in capsys.readouterr().err


def test_joint_names_that_are_not_the_scenes_are_named(tmp_path):
    path = _bag(tmp_path / 'b', joint_names=('finger_a', 'finger_b'))
    with pytest.raises(S.SeriesError) as e:
        S.read_series(path)
    assert "['finger_a', 'finger_b']" in str(e.value) and 'right_finger_joint' in str(e.value)


def test_a_pose_in_another_frame_is_refused_naming_it(tmp_path):
    path = _bag(tmp_path / 'b', frame='camera_link')
    with pytest.raises(S.SeriesError) as e:
        S.read_series(path)
    assert "'camera_link'" in str(e.value) and 'gripper_base' in str(e.value)


def test_non_finite_samples_are_skipped_and_counted(tmp_path):
    t, pos, vel, eff, pose = _channels()
    eff = eff.copy()
    eff[[5, 17, 100], 1] = np.nan
    pose = pose.copy()
    pose[3, 0] = np.inf
    S.write_series(tmp_path / 'b', t, pos, vel, eff, t_pose=t, pose=pose)
    s = S.read_series(tmp_path / 'b')
    assert s.skipped == {'/joint_states': 3, '/object_pose/measured': 1}
    assert len(s.t) == N - 3 and len(s.t_pose) == N - 1 and np.all(np.isfinite(s.effort))


def test_a_bag_cut_short_is_read_to_its_last_complete_chunk(tmp_path):
    t, pos, vel, eff, pose = _channels(4000)
    path = tmp_path / 'b'
    S.write_series(path, t, pos, vel, eff, t_pose=t, pose=pose, chunk_bytes=64 * 1024)
    mcap = glob.glob(str(path / '*.mcap'))[0]
    size = os.path.getsize(mcap)
    with open(mcap, 'r+b') as fh:  # the recorder killed mid-write
        fh.truncate(int(size * 0.6))
    s = S.read_series(path)
    assert s.truncated
    assert 0.3 * len(t) < len(s.t) < 0.6 * len(t)
    np.testing.assert_allclose(s.t, t[: len(s.t)], atol=1e-9)  # a prefix, nothing reordered


def test_identify_cli_answers(tmp_path, capsys):
    path = _bag(tmp_path / 'b')
    assert cli.main(['identify', str(path), '--fit', 'E,stiffness']) == 2
    assert "'stiffness' is not a fittable parameter" in capsys.readouterr().err
    # no settled window (the joints never rest for the dwell: 0.4 s of ramp)
    t, pos, vel, eff, pose = _channels()
    pos = pos + np.linspace(0, 0.05, N)[:, None]
    S.write_series(tmp_path / 'moving', t, pos, vel, eff, t_pose=t, pose=pose)
    assert cli.main(['identify', str(tmp_path / 'moving'), '--fit', 'E']) == 2
    err = capsys.readouterr().err
    assert 'gripper.E: nothing in the data identifies it' in err and 'settled holds' in err


def test_press_table_identifies_E(tmp_path, capsys):
    """The Fig. 7 experiment: forces of the parallel law at E_true, 1 % noise."""
    from soft_gripper.core import fingertip as ft

    rng = np.random.default_rng(4)
    E_true = 0.232e6 * 0.8
    rows = ['theta_p_deg,d_m,force_N']
    for d in (0.002, 0.004, 0.006):
        for th in range(-30, 31, 10):
            f = float(ft.parallel_normal_force(d, math.radians(th), E_true))
            rows.append(f'{th},{d},{f * (1 + 0.01 * rng.normal())}')
    (tmp_path / 'press.csv').write_text('\n'.join(rows) + '\n')
    assert (
        cli.main(['identify', '--press', str(tmp_path / 'press.csv'), '--fit', 'E', '--json']) == 0
    )
    out = json.loads(capsys.readouterr().out)
    (p,) = out['parameters']
    assert p['name'] == 'gripper.E' and p['ci95'][0] <= E_true <= p['ci95'][1]
    assert abs(p['value'] / E_true - 1) < 0.01
    (tmp_path / 'bad.csv').write_text('theta,d_m,force_N\n1,2,3\n')
    assert cli.main(['identify', '--press', str(tmp_path / 'bad.csv')]) == 2
    assert 'no column theta_p_deg or theta_p' in capsys.readouterr().err


def test_the_cdr_reader_decodes_as_rosbags_does():
    """The reader's own little-endian decoder against rosbags' general one."""
    from soft_gripper.io.bags import float64_array_cdr, joint_state_cdr, pose_cdr, typestore

    ts = typestore()
    js = joint_state_cdr(
        12.345, [0.1, -0.2], [1, 2], [3, 4], names=('left_finger_joint', 'right_finger_joint')
    )
    a, b = (
        S._decode(js, 'sensor_msgs/msg/JointState'),
        ts.deserialize_cdr(js, 'sensor_msgs/msg/JointState'),
    )
    assert (a.header.stamp.sec, a.header.stamp.nanosec, a.name) == (
        b.header.stamp.sec,
        b.header.stamp.nanosec,
        b.name,
    )
    for f in ('position', 'velocity', 'effort'):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    ps = pose_cdr(3.5, 0.01, 0.07, 0.2, frame='cam')
    a, b = (
        S._decode(ps, 'geometry_msgs/msg/PoseStamped'),
        ts.deserialize_cdr(ps, 'geometry_msgs/msg/PoseStamped'),
    )
    assert a.header.frame_id == b.header.frame_id == 'cam'
    assert (a.pose.position.y, a.pose.orientation.z) == (b.pose.position.y, b.pose.orientation.z)
    fa = float64_array_cdr([1.5, -2.5])
    np.testing.assert_array_equal(
        S._decode(fa, 'std_msgs/msg/Float64MultiArray').data,
        ts.deserialize_cdr(fa, 'std_msgs/msg/Float64MultiArray').data,
    )
    with pytest.raises(ValueError):
        S._decode(bytes(js)[:30], 'sensor_msgs/msg/JointState')


def test_multi_start_over_local_processes_reaches_the_same_optimum():
    """--starts N: N starts in worker processes; the best one is refined here."""
    from soft_gripper.core import fingertip as ft
    from soft_gripper.identify import estimate, parameters
    from soft_gripper.identify.press import PressExperiment
    from soft_gripper.io.scene_files import load_scene

    th, d = np.meshgrid(np.radians([-20, 0, 20]), [0.002, 0.005])
    table = np.column_stack(
        [th.ravel(), d.ravel(), ft.parallel_normal_force(d.ravel(), th.ravel(), 3.0e5)]
    )
    scene = load_scene()
    P = parameters.resolve(['E'])
    one = estimate.fit(scene, [PressExperiment(table)], P)
    three = estimate.fit(scene, [PressExperiment(table)], P, starts=3, seed=7)
    assert three.starts == 3 and three.evaluations > one.evaluations
    assert abs(three.value[0] / 3.0e5 - 1) < 1e-9 and abs(one.value[0] / 3.0e5 - 1) < 1e-9


def test_messages_of_differing_layouts_are_decoded_one_by_one(tmp_path):
    """Joint states that sometimes carry a third joint: no common layout, same values."""
    from soft_gripper.io.bags import BagWriter, default_qos, joint_state_cdr

    with BagWriter(tmp_path / 'b') as bag:
        bag.add_topic(S.JOINT_TOPIC, 'sensor_msgs/msg/JointState', [default_qos(S.JOINT_TOPIC)])
        for k in range(10):
            names = (
                ('wrist', 'left_finger_joint', 'right_finger_joint')
                if k % 2
                else ('right_finger_joint', 'left_finger_joint')
            )
            vals = [9.0, -0.01 * k, 0.01 * k] if k % 2 else [0.01 * k, -0.01 * k]
            bag.write(
                S.JOINT_TOPIC,
                int(k * 1e6),
                joint_state_cdr(k * 1e-3, vals, vals, vals, names=names),
            )
    s = S.read_series(tmp_path / 'b', require_pose=False)
    np.testing.assert_allclose(s.position[:, 0], 0.01 * np.arange(10))
    np.testing.assert_allclose(s.effort[:, 1], -0.01 * np.arange(10))
