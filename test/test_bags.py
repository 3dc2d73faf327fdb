"""Offline bags, bag reading, bag-info and the plot command (no DDS).

* The offline bag opens with Foxglove's ``mcap`` + ``mcap-ros2-support`` and
  with ``rosbags``; counts per topic equal what was written; the data equal
  the simulation's samples.
* ``metadata.yaml`` is valid rosbag2 version 9 (fields checked).
* The offline serialization decodes, through rclpy, to the messages the
  live nodes build with ``nodes/messages.py`` (same types, same layout).
* A :class:`BagWriter` bag is readable after every flush, before closing.
* ``record`` refuses an existing output; ``plot`` writes each PNG and the
  plotted series equal the bag's data; ``plot --model fingertip`` gives the
  Fig. 7 laws.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import yaml
from deps import require  # noqa: E402

require('rosbags')

from soft_gripper import bag_commands  # noqa: E402
from soft_gripper.core.simulation import simulate  # noqa: E402
from soft_gripper.io import bags, offline_record, plots  # noqa: E402
from soft_gripper.io.scene_files import load_scene  # noqa: E402

PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'
PER_SAMPLE = ('/joint_states', '/effort_controller/commands', '/object_pose/simulated', '/clock')


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    """A two-motion Table II run (fast fixed-step settings) and its offline bag."""
    scene = load_scene()
    scene = dataclasses.replace(scene, motions=scene.motions[:2])
    result = simulate(scene, integrator='rosenbrock_w2', step_s=1e-3)
    path = tmp_path_factory.mktemp('bags') / 'offline'
    counts = offline_record.record_offline(scene, path, result=result, predict_rate_hz=10.0)
    return scene, result, path, counts


def _meta(path):
    return yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


# --------------------------------------------------------------------------- counts and readers


def test_counts_per_topic_match_what_was_written(run):
    scene, result, path, counts = run
    n = len(result.samples)
    assert set(counts) == set(bags.DEFAULT_TOPICS)
    for topic in PER_SAMPLE:
        assert counts[topic] == n, topic
    assert counts['/pid_controller/reference'] == len(scene.motions)
    n_wrench = len(range(0, n, 10))  # 100 Hz of 1 kHz samples
    assert counts['/fingertip/right/wrench'] == counts['/fingertip/left/wrench'] == n_wrench
    t_pred, _ = offline_record.predicted_poses(result, 10.0)
    assert counts['/object_pose/predicted'] == len(t_pred) > 0
    info = bags.bag_info(path)
    assert {t['name']: t['count'] for t in info['topics']} == counts
    assert {t['name']: t['type'] for t in info['topics']} == bags.CONTRACT_TOPICS
    assert info['message_count'] == sum(counts.values())
    assert info['duration_s'] == pytest.approx(scene.duration_s)
    assert info['complete']


def test_metadata_is_rosbag2_v9(run):
    _, _, path, counts = run
    m = _meta(path)
    assert m['version'] == 9
    assert m['storage_identifier'] == 'mcap'
    assert m['ros_distro'] == 'jazzy'
    assert m['compression_format'] == '' and m['compression_mode'] == ''
    files = m['relative_file_paths']
    assert len(files) == 1 and files[0].endswith('.mcap') and (path / files[0]).is_file()
    assert m['message_count'] == sum(counts.values())
    assert m['starting_time']['nanoseconds_since_epoch'] == 0  # simulated time
    assert m['duration']['nanoseconds'] == round(2.0e9)
    assert m['files'][0]['path'] == files[0]
    assert m['files'][0]['message_count'] == m['message_count']
    ts = bags.typestore()
    qos_keys = {
        'history',
        'depth',
        'reliability',
        'durability',
        'deadline',
        'lifespan',
        'liveliness',
        'liveliness_lease_duration',
        'avoid_ros_namespace_conventions',
    }
    by_name = {}
    for entry in m['topics_with_message_count']:
        tm = entry['topic_metadata']
        by_name[tm['name']] = tm
        assert entry['message_count'] == counts[tm['name']]
        assert tm['type'] == bags.CONTRACT_TOPICS[tm['name']]
        assert tm['serialization_format'] == 'cdr'
        assert tm['type_description_hash'] == ts.hash_rihs01(tm['type'])
        assert tm['type_description_hash'].startswith('RIHS01_')
        # v9: offered_qos_profiles is a YAML list of mappings (v8: a string)
        assert isinstance(tm['offered_qos_profiles'], list)
        for q in tm['offered_qos_profiles']:
            assert set(q) == qos_keys
            assert set(q['deadline']) == {'sec', 'nsec'}
    assert by_name['/clock']['offered_qos_profiles'][0]['reliability'] == 'best_effort'
    assert by_name['/joint_states']['offered_qos_profiles'][0]['reliability'] == 'reliable'


def test_foxglove_mcap_reader_reads_the_offline_bag(run):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    _, result, path, counts = run
    mcap_file = path / _meta(path)['relative_file_paths'][0]
    with open(mcap_file, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        by_id = {c.id: c for c in summary.channels.values()}
        stats = {
            by_id[cid].topic: n for cid, n in summary.statistics.channel_message_counts.items()
        }
        assert stats == counts
        for ch in summary.channels.values():
            assert ch.message_encoding == 'cdr'
            assert summary.schemas[ch.schema_id].encoding == 'ros2msg'
        theta1, stamps = [], []
        for _, _, msg, ros in reader.iter_decoded_messages(topics=['/joint_states']):
            theta1.append(ros.position[0])
            stamps.append(ros.header.stamp.sec + ros.header.stamp.nanosec * 1e-9)
            assert msg.log_time == ros.header.stamp.sec * 10**9 + ros.header.stamp.nanosec
    np.testing.assert_allclose(theta1, result.column('theta1'), rtol=0, atol=0)
    np.testing.assert_allclose(stamps, result.column('t'), atol=1e-9)


def test_extraction_equals_the_simulation(run):
    scene, result, path, _ = run
    c = result.column
    data = bags.extract(path)
    js = data.topics['/joint_states']
    np.testing.assert_allclose(js.t, c('t'), atol=1e-9)
    np.testing.assert_array_equal(js.col('position_right'), c('theta1'))
    np.testing.assert_array_equal(js.col('position_left'), c('theta2'))
    np.testing.assert_array_equal(js.col('velocity_right'), c('theta1d'))
    np.testing.assert_array_equal(js.col('effort_left'), c('u2'))
    sim = data.topics['/object_pose/simulated']
    np.testing.assert_array_equal(sim.col('x'), c('x'))
    np.testing.assert_allclose(sim.col('theta'), c('theta'), atol=1e-15)
    ref = data.topics['/pid_controller/reference']
    np.testing.assert_allclose(ref.t, scene.motion_starts())
    np.testing.assert_array_equal(ref.values, [m.theta_d for m in scene.motions])
    W = offline_record.contact_wrenches(result)
    k = offline_record.wrench_indices(result, 100.0)
    for tip, topic in enumerate(('/fingertip/right/wrench', '/fingertip/left/wrench')):
        np.testing.assert_array_equal(data.topics[topic].values, W[k, tip])
        np.testing.assert_allclose(data.topics[topic].t, c('t')[k], atol=1e-9)
    # the grasp holds the object up: the fingertips' vertical forces carry its weight
    fy = W[-1, :, 1].sum()
    assert fy == pytest.approx(scene.gripper.m * scene.gripper.g, rel=1e-3)
    np.testing.assert_allclose(data.topics['/clock'].t, c('t'), atol=1e-9)
    cmd = data.topics['/effort_controller/commands']
    np.testing.assert_array_equal(cmd.values, np.column_stack([c('u1'), c('u2')]))
    t_pred, P = offline_record.predicted_poses(result, 10.0)
    pred = data.topics['/object_pose/predicted']
    np.testing.assert_allclose(pred.t, t_pred, atol=1e-9)
    np.testing.assert_allclose(pred.values, P, atol=1e-15)


def test_offline_messages_decode_like_the_nodes_messages():
    """Offline (rosbags typestore) and live (rclpy + messages.py) messages agree."""
    require('rclpy')
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from rclpy.serialization import deserialize_message, serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from soft_gripper.nodes import messages as M

    t = 1.234567891
    cases = [
        (
            bags.joint_state_cdr(t, [0.1, -0.2], [0.3, 0.4], [1.5, -2.5]),
            JointState,
            M.arrays_to_joint_state(t, bags.JOINT_NAMES, [0.1, -0.2], [0.3, 0.4], [1.5, -2.5]),
        ),
        (
            bags.pose_cdr(t, 0.01, 0.07, -0.3),
            PoseStamped,
            M.pose_stamped(t, bags.FRAME_ID, 0.01, 0.07, -0.3),
        ),
        (
            bags.wrench_cdr(t, -50.0, 1.5, 0.02),
            WrenchStamped,
            M.wrench_stamped(t, bags.FRAME_ID, -50.0, 1.5, 0.02),
        ),
        (
            bags.float64_array_cdr([0.1, 0.2]),
            Float64MultiArray,
            M.make_float64_multiarray([0.1, 0.2]),
        ),
        (bags.clock_cdr(t), Clock, M.clock_msg(t)),
    ]
    for raw, cls, expected in cases:
        assert deserialize_message(bytes(raw), cls) == expected, cls.__name__
        assert len(raw) == len(serialize_message(expected)), cls.__name__


def test_writer_bag_is_readable_after_each_flush_before_close(tmp_path):
    from mcap.reader import make_reader

    path = tmp_path / 'live'
    w = bags.BagWriter(path).open()
    assert bags.bag_info(path)['message_count'] == 0  # readable from the start
    w.add_topic('/clock', 'rosgraph_msgs/msg/Clock', [bags.qos_best_effort()])
    for k in range(1, 4):
        for i in range(100):
            j = (k - 1) * 100 + i
            w.write('/clock', j * 10**6, bags.clock_cdr(j * 1e-3))
        w.flush()
        info = bags.bag_info(path)
        assert not info['complete']
        assert info['topics'][0]['count'] == 100 * k
        with open(w.storage_file, 'rb') as f:
            assert sum(1 for _ in make_reader(f).iter_messages()) == 100 * k
    w.write('/clock', 10**9, bags.clock_cdr(1.0))  # not flushed: may be lost
    w.close()
    info = bags.bag_info(path)
    assert info['complete'] and info['message_count'] == 301


# --------------------------------------------------------------------------- commands


def test_record_command_and_overwrite_refusal(tmp_path, capsys):
    out = tmp_path / 'rec'
    argv = [
        'record',
        'table2',
        '--out',
        str(out),
        '--integrator',
        'rosenbrock_w2',
        '--step',
        '1e-3',
        '--predict-rate',
        '2',
    ]
    scene_file = tmp_path / 'short.yaml'
    src = yaml.safe_load(open(load_scene().source))
    src['schedule']['motions_deg'] = src['schedule']['motions_deg'][:1]
    scene_file.write_text(yaml.safe_dump(src))
    argv[1] = str(scene_file)
    assert bag_commands.main(argv) == 0
    n = bags.bag_info(out)['message_count']
    mtime = (out / 'metadata.yaml').stat().st_mtime_ns
    assert bag_commands.main(argv) == 2
    assert 'refusing to overwrite' in capsys.readouterr().err
    assert (out / 'metadata.yaml').stat().st_mtime_ns == mtime
    assert bag_commands.main(argv + ['--overwrite']) == 0
    assert bags.bag_info(out)['message_count'] == n
    # never deletes a directory that is not a bag, even when asked to overwrite
    other = tmp_path / 'notabag'
    other.mkdir()
    (other / 'notes.txt').write_text('precious')
    argv[3] = str(other)
    assert bag_commands.main(argv + ['--overwrite']) == 2
    assert (other / 'notes.txt').read_text() == 'precious'


def test_bag_info_command(run, capsys):
    _, _, path, counts = run
    assert bag_commands.main(['bag-info', str(path)]) == 0
    text = capsys.readouterr().out
    assert 'Storage id:        mcap' in text
    for topic, n in counts.items():
        assert f'Count: {n} ' in text and topic in text
    assert bag_commands.main(['bag-info', str(path), '--json']) == 0
    info = json.loads(capsys.readouterr().out)
    assert info['version'] == 9
    assert bag_commands.main(['bag-info', str(path / 'missing')]) == 2


def test_plot_command_writes_each_png(run, tmp_path, capsys):
    _, _, path, _ = run
    out = tmp_path / 'figs'
    assert bag_commands.main(['plot', str(path), '--out', str(out)]) == 0
    assert bag_commands.main(['plot', '--model', 'fingertip', '--out', str(out)]) == 0
    for name in plots.BAG_FIGURES + plots.MODEL_FIGURES:
        f = out / name
        assert f.is_file(), name
        assert f.read_bytes()[:8] == PNG_SIGNATURE, name
    assert bag_commands.main(['plot', '--out', str(out)]) == 2


def test_plotted_data_equal_the_bag_data(run, tmp_path):
    _, _, path, _ = run
    series = plots.plot_bag(path, tmp_path)
    data = bags.extract(path)
    js = data.topics['/joint_states']
    ja = series['fig14ab_joint_angles.png']
    np.testing.assert_array_equal(ja['theta1'][0], js.t)
    np.testing.assert_array_equal(ja['theta1'][1], np.degrees(js.col('position_right')))
    np.testing.assert_array_equal(ja['theta2'][1], np.degrees(js.col('position_left')))
    ref = data.topics['/pid_controller/reference']
    np.testing.assert_array_equal(ja['theta1_desired'][0][:-1], ref.t)
    np.testing.assert_array_equal(ja['theta2_desired'][1][:-1], np.degrees(ref.values[:, 1]))
    assert ja['theta1_desired'][0][-1] == pytest.approx(js.t[-1])  # held to the end
    pose = series['fig14cde_object_pose.png']
    sim, pred = data.topics['/object_pose/simulated'], data.topics['/object_pose/predicted']
    np.testing.assert_array_equal(pose['x_simulated'][1], sim.col('x') * 1e3)
    np.testing.assert_array_equal(pose['y_simulated'][1], sim.col('y') * 1e3)
    np.testing.assert_array_equal(pose['theta_simulated'][1], np.degrees(sim.col('theta')))
    np.testing.assert_array_equal(pose['theta_predicted'][0], pred.t)
    np.testing.assert_array_equal(pose['x_predicted'][1], pred.col('x') * 1e3)
    tx = series['fig10_theta_vs_x.png']
    np.testing.assert_array_equal(tx['simulated'][0], sim.col('x') * 1e3)
    np.testing.assert_array_equal(tx['simulated'][1], np.degrees(sim.col('theta')))
    np.testing.assert_array_equal(tx['predicted'][1], np.degrees(pred.col('theta')))


def test_a_bag_without_object_poses_plots_the_joints_and_says_why_not_the_rest(tmp_path):
    from soft_gripper.io.series import write_series

    path = tmp_path / 'joints_only'
    t = np.linspace(0.0, 1.0, 11)
    q = np.zeros((11, 2))
    write_series(path, t, q, q, q)
    assert list(plots.plot_bag(path, tmp_path)) == ['fig14ab_joint_angles.png']
    data = bags.extract(path)
    for fn, what in (
        (plots.plot_object_pose, 'cannot plot the object pose'),
        (plots.plot_theta_vs_x, 'cannot plot θ_obj against x'),
    ):
        with pytest.raises(ValueError, match=what) as e:
            fn(data, tmp_path / 'x.png')
        assert str(path) in str(e.value) and '/object_pose/simulated' in str(e.value)


def test_fingertip_model_figure_data(tmp_path):
    from soft_gripper.core.params import GripperParams

    p = GripperParams()
    series = plots.plot_fingertip_model(tmp_path)['fig7_fingertip_force.png']
    assert len(series) == 8
    for d in plots.FINGERTIP_D_MM:
        th, fpar = series[f'parallel d={d:g} mm']
        _, frad = series[f'radial d={d:g} mm']
        k = math.pi * p.E * (d * 1e-3) ** 2
        np.testing.assert_allclose(frad, k)
        np.testing.assert_allclose(fpar, k / np.cos(np.radians(th)))
        # drawn only where the flattened cap's edge stays below 90 deg
        edge = np.abs(np.radians(th)) + math.acos(1 - d * 1e-3 / p.a)
        assert edge.max() < math.pi / 2
    assert (tmp_path / 'fig7_fingertip_force.png').read_bytes()[:8] == PNG_SIGNATURE


def test_soft_gripper_cli_registers_the_bag_commands(run, capsys):
    from soft_gripper import cli

    _, _, path, counts = run
    assert cli.main(['bag-info', str(path), '--json']) == 0
    info = json.loads(capsys.readouterr().out)
    assert {t['name']: t['count'] for t in info['topics']} == counts
    with pytest.raises(SystemExit):
        cli.main(['plot', '--help'])
    assert '--model' in capsys.readouterr().out


def test_offline_bag_commands_load_no_ros(run, tmp_path):
    """record / plot / bag-info work in a pip install without the ROS extra."""
    import subprocess
    import sys

    _, _, path, _ = run
    code = f"""
import sys, io, contextlib
from soft_gripper import bag_commands
with contextlib.redirect_stdout(io.StringIO()):
    assert bag_commands.main(['bag-info', {str(path)!r}]) == 0
    assert bag_commands.main(['plot', {str(path)!r}, '--model', 'fingertip',
                              '--out', {str(tmp_path)!r}]) == 0
ros = sorted(n for n in sys.modules if n.split('.')[0] in ('rclpy', 'rosidl_runtime_py'))
print('ROS_MODULES', ros)
"""
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert 'ROS_MODULES []' in out.stdout, out.stdout
