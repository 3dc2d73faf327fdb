"""``bag_recorder`` as a real process over DDS (test/ros_harness.py).

Covers: messages published by a test node are recorded unchanged (the raw
CDR bytes) with the right count per topic; SIGINT and SIGTERM leave a
complete bag (MCAP summary, final metadata.yaml, Foxglove's reader and
rosbags both read it); SIGKILL mid-run leaves a bag rosbags reads up to at
least one second before the kill; an existing output is refused; a topic of
unknown type appearing later is picked up.
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from deps import require  # noqa: E402
from ros_harness import ros_args  # noqa: E402

require('rclpy')
require('rosbags')

from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray, String  # noqa: E402

from soft_gripper.io import bags  # noqa: E402
from soft_gripper.nodes import messages  # noqa: E402
from soft_gripper.nodes.bag_recorder import RECORDED_TOPICS, publisher_names  # noqa: E402

BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)


def _raw(path: Path):
    """{topic: [raw bytes, ...]} read with rosbags."""
    from rosbags.rosbag2 import Reader

    out = {}
    with Reader(path) as r:
        for conn, _, data in r.messages():
            out.setdefault(conn.topic, []).append(bytes(data))
    return out


def _start(ros_processes, out: Path, **params):
    proc = ros_processes.start(
        'bag_recorder', *ros_args(output=out, discovery_timeout_s=1.0, **params)
    )
    ros_processes.wait_for_log(proc, r'recording \d+ topic')
    return proc


def _joint_state(i: int) -> JointState:
    return messages.arrays_to_joint_state(
        float(i) * 1e-3, bags.JOINT_NAMES, [i * 1e-3, -i * 1e-3], [0.1, 0.2], [1.0, 2.0]
    )


@pytest.mark.parametrize('stop_signal', [signal.SIGINT, signal.SIGTERM])
def test_signal_closes_complete_bag(ros_processes, ros_node, tmp_path, stop_signal):
    out = tmp_path / 'bag'
    proc = _start(ros_processes, out)
    js = ros_node.publisher('/joint_states', JointState, 10)
    ref = ros_node.publisher('/pid_controller/reference', Float64MultiArray, 10)
    clk = ros_node.publisher('/clock', Clock, BEST_EFFORT)
    for pub in (js, ref, clk):
        ros_node.wait_for_subscribers(pub)
    ros_node.spin_for(0.5)  # let the reliable sessions settle
    sent_js, sent_ref = [], []
    n_clock = 0
    for i in range(150):
        m = _joint_state(i)
        js.publish(m)
        sent_js.append(m)
        clk.publish(messages.clock_msg(i * 1e-3))
        n_clock += 1
        if i % 50 == 0:
            r = messages.make_float64_multiarray([0.1 * i, -0.1 * i])
            ref.publish(r)
            sent_ref.append(r)
        ros_node.spin_for(0.004)
    ros_node.spin_for(1.0)  # delivery
    ros_processes.kill(proc, stop_signal)
    assert ros_processes.wait_for_exit(proc, 15.0) == 0, ros_processes.describe()
    assert 'closed' in proc.output()

    raw = _raw(out)
    # reliable topics: every message, in order, stored as the CDR received: same
    # length as the sender's serialization and decoding to the sent message (CDR
    # padding bytes are unspecified, so bytes are compared through decoding)
    for topic, cls, sent in (
        ('/joint_states', JointState, sent_js),
        ('/pid_controller/reference', Float64MultiArray, sent_ref),
    ):
        assert len(raw[topic]) == len(sent), topic
        assert [len(b) for b in raw[topic]] == [len(serialize_message(m)) for m in sent]
        assert [deserialize_message(b, cls) for b in raw[topic]] == sent
    # best effort over localhost: nearly all
    assert 0.9 * n_clock <= len(raw['/clock']) <= n_clock

    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['custom_data']['soft_gripper.complete'] == 'true'
    counts = {
        t['topic_metadata']['name']: t['message_count'] for t in meta['topics_with_message_count']
    }
    assert counts['/joint_states'] == len(sent_js)
    assert counts['/pid_controller/reference'] == len(sent_ref)
    qos = {
        t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles']
        for t in meta['topics_with_message_count']
    }
    assert qos['/clock'][0]['reliability'] == 'best_effort'
    assert qos['/joint_states'][0]['reliability'] == 'reliable'

    # an independent reader: Foxglove's mcap + mcap-ros2-support, through the summary
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(out / meta['relative_file_paths'][0], 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_summary() is not None
        positions = [
            m.position[0] for _, _, _, m in reader.iter_decoded_messages(topics=['/joint_states'])
        ]
    assert positions == pytest.approx([i * 1e-3 for i in range(150)])


def test_sigkill_leaves_bag_readable_up_to_last_flush(ros_processes, ros_node, tmp_path):
    out = tmp_path / 'bag'
    proc = _start(ros_processes, out, flush_period_s=0.25)
    js = ros_node.publisher('/joint_states', JointState, 10)
    ros_node.wait_for_subscribers(js)
    ros_node.spin_for(0.5)
    sent_at = []
    t0 = time.monotonic()
    i = 0
    while time.monotonic() - t0 < 3.0:
        js.publish(_joint_state(i))
        sent_at.append(time.monotonic())
        i += 1
        ros_node.spin_for(0.01)
    t_kill = time.monotonic()
    ros_processes.kill(proc, signal.SIGKILL)
    ros_processes.wait_for_exit(proc, 10.0)
    assert proc.returncode == -signal.SIGKILL

    info = bags.bag_info(out)
    assert info['version'] == 9 and not info['complete']
    data = bags.extract(out, ['/joint_states'])
    got = data.topics['/joint_states'].col('position_right')
    idx = [round(v * 1e3) for v in got]
    # everything published up to one second before the kill is there, in order
    must = sum(1 for t in sent_at if t <= t_kill - 1.0)
    assert must > 50
    assert idx[:must] == list(range(must)), (must, idx[:10], len(idx))
    assert info['topics'][[t['name'] for t in info['topics']].index('/joint_states')][
        'count'
    ] == len(idx)


def test_refuses_existing_output_unless_overwrite(ros_processes, tmp_path):
    out = tmp_path / 'bag'
    out.mkdir()
    (out / 'metadata.yaml').write_text('keep me')
    proc = ros_processes.start('bag_recorder', '--ros-args', '-p', f'output:={out}')
    assert ros_processes.wait_for_exit(proc, 20.0) == 1
    assert 'refusing to overwrite' in proc.output()
    assert (out / 'metadata.yaml').read_text() == 'keep me'

    proc = _start(ros_processes, out, overwrite=True)
    ros_processes.kill(proc, signal.SIGINT)
    assert ros_processes.wait_for_exit(proc, 15.0) == 0
    assert bags.bag_info(out)['complete']


def test_picks_up_topic_of_unknown_type_appearing_later(ros_processes, ros_node, tmp_path):
    out = tmp_path / 'bag'
    proc = _start(
        ros_processes,
        out,
        topics="['/joint_states', '/late_chatter']",
        discovery_period_s=0.2,
    )
    ros_processes.wait_for_log(proc, r'no publisher yet on .*/late_chatter')
    pub = ros_node.publisher('/late_chatter', String, 10)
    ros_node.wait_for_subscribers(pub)
    ros_node.spin_for(0.5)
    for i in range(20):
        pub.publish(String(data=f'hello {i}'))
        ros_node.spin_for(0.01)
    ros_node.spin_for(0.5)
    ros_processes.kill(proc, signal.SIGINT)
    assert ros_processes.wait_for_exit(proc, 15.0) == 0
    texts = [m.data for topic, _, m in bags.read_messages(out, ['/late_chatter'])]
    assert texts == [f'hello {i}' for i in range(20)]
    info = bags.bag_info(out)
    types = {t['name']: t['type'] for t in info['topics']}
    assert types['/late_chatter'] == 'std_msgs/msg/String'


def test_keeps_up_with_the_simulator_rate(ros_processes, ros_node, tmp_path):
    """gripper_sim's 1 kHz state loop: /joint_states and the pose, 2 k messages/s.

    Reliable on both sides with histories deep enough for the whole burst, so that a
    momentarily slow recorder (CI shares two cores) is caught up by retransmission, as
    with a real simulator publishing reliably; a message lost is then a recorder bug."""
    from geometry_msgs.msg import PoseStamped

    out = tmp_path / 'bag'
    proc = _start(ros_processes, out)
    n = 1500
    js = ros_node.publisher('/joint_states', JointState, n)
    pose = ros_node.publisher('/object_pose/simulated', PoseStamped, n)
    for pub in (js, pose):
        ros_node.wait_for_subscribers(pub)
    ros_node.spin_for(0.5)
    t0 = time.monotonic()
    for i in range(n):
        js.publish(_joint_state(i))
        pose.publish(messages.pose_stamped(i * 1e-3, bags.FRAME_ID, 0.0, 0.07, 0.0))
        while time.monotonic() < t0 + (i + 1) * 1e-3:
            pass
    ros_node.spin_for(3.0)
    ros_processes.kill(proc, signal.SIGINT)
    assert ros_processes.wait_for_exit(proc, 15.0) == 0
    counts = {t['name']: t['count'] for t in bags.bag_info(out)['topics']}
    assert counts['/joint_states'] == n
    assert counts['/object_pose/simulated'] == n


#: A Fast DDS profile for the stall test's publisher: a reliable writer announces what it
#: sent every 20 ms instead of every 3 s, so that what the transport lost while the reader
#: was stopped is resent within the recorder's drain
_FAST_HEARTBEAT = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="stall_test_writer" is_default_profile="true">
    <times><heartbeatPeriod><sec>0</sec><nanosec>20000000</nanosec></heartbeatPeriod></times>
  </data_writer>
</profiles>
"""

#: The stall test's publisher, a process of its own (a Fast DDS profile is read once per
#: process): n joint states, state 0 when matched, the rest when ``go`` exists
_STALL_PUBLISHER = """
import sys, time
from pathlib import Path
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from soft_gripper.io import bags
from soft_gripper.nodes import messages
n, d = int(sys.argv[1]), Path(sys.argv[2])
rclpy.init()
node = rclpy.create_node('stall_publisher')
pub = node.create_publisher(
    JointState, '/joint_states', QoSProfile(depth=n, reliability=ReliabilityPolicy.RELIABLE)
)
def state(i):
    return messages.arrays_to_joint_state(
        float(i) * 1e-3, bags.JOINT_NAMES, [i * 1e-3, -i * 1e-3], [0.1, 0.2], [1.0, 2.0]
    )
end = time.monotonic() + 60.0
while pub.get_subscription_count() < 1 and time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
pub.publish(state(0))
print('published state 0', flush=True)
while not (d / 'go').exists() and time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.01)
for i in range(1, n):
    pub.publish(state(i))
print(f'published {n} states', flush=True)
while not (d / 'end').exists() and time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.01)
"""


def test_ctrl_c_after_a_stall_writes_what_the_recorder_had_received(ros_processes, tmp_path):
    """A recorder that fell behind (here: stopped while 200 states were published) and is
    then interrupted at once writes every state before it closes the bag.

    A stopped process takes nothing off its transport, and what the transport holds for it
    meanwhile varies: after an earlier test had SIGKILLed a recorder, bags of this test held
    only the first 7-38 states, whether 10, 200 or 500 were sent. The rest is resent at the
    reliable writer's next heartbeat, by default 3 s later, long after the drain; this
    test's publisher announces every 20 ms (a Fast DDS profile), so the states reach the
    recorder during its drain, and what the bag lacks is the recorder's loss.
    """
    import sys

    out = tmp_path / 'bag'
    proc = _start(ros_processes, out)
    n = 200
    (tmp_path / 'writer.xml').write_text(_FAST_HEARTBEAT)
    pub = ros_processes.start_command(
        [sys.executable, '-c', _STALL_PUBLISHER, str(n), str(tmp_path)],
        name='stall_publisher',
        env_extra={'FASTRTPS_DEFAULT_PROFILES_FILE': str(tmp_path / 'writer.xml')},
    )
    ros_processes.wait_for_log(pub, r'published state 0')
    time.sleep(0.5)
    os.kill(proc.pid, signal.SIGSTOP)
    try:
        (tmp_path / 'go').touch()
        ros_processes.wait_for_log(pub, rf'published {n} states')
        time.sleep(0.5)
    finally:
        os.kill(proc.pid, signal.SIGCONT)
    ros_processes.kill(proc, signal.SIGINT)  # at once: the states are still queued
    assert ros_processes.wait_for_exit(proc, 15.0) == 0, proc.describe()
    (tmp_path / 'end').touch()
    assert 'Exception in' not in proc.output(), proc.output()
    counts = {t['name']: t['count'] for t in bags.bag_info(out)['topics']}
    assert counts['/joint_states'] == n, (counts, proc.output()[-2000:])


def test_records_latched_reference_published_before_start(ros_processes, ros_node, tmp_path):
    """grasp_sequencer latches /pid_controller/reference (transient local)."""
    from rclpy.qos import DurabilityPolicy

    latched = QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )
    ref = ros_node.publisher('/pid_controller/reference', Float64MultiArray, latched)
    first = messages.make_float64_multiarray([0.1, 0.1])
    ref.publish(first)  # before the recorder exists
    out = tmp_path / 'bag'
    proc = _start(ros_processes, out)
    ros_processes.wait_for_log(
        proc,
        r'/pid_controller/reference \[std_msgs/msg/Float64Multi'
        r'Array\] \(reliable, transient local\)',
    )
    ros_node.spin_for(1.0)
    second = messages.make_float64_multiarray([0.3, -0.2])
    ref.publish(second)
    ros_node.spin_for(1.0)
    ros_processes.kill(proc, signal.SIGINT)
    assert ros_processes.wait_for_exit(proc, 15.0) == 0
    got = [list(msg.data) for _, _, msg in bags.read_messages(out, ['/pid_controller/reference'])]
    assert got == [[0.1, 0.1], [0.3, -0.2]]  # the latched one once, then the new one
    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    tm = [
        t['topic_metadata']
        for t in meta['topics_with_message_count']
        if t['topic_metadata']['name'] == '/pid_controller/reference'
    ][0]
    assert tm['offered_qos_profiles'][0]['durability'] == 'transient_local'


def test_records_the_live_nodes_like_the_offline_bag(ros_processes, ros_node, tmp_path):
    """The demo's node graph (lockstep sim, PID, predictor, sequencer) on simulated time,
    a two-motion sequence: the bag has every contract topic with the offline bag's types,
    all the joint states published, bag time = simulated time, and both readers read it."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    seq_file = tmp_path / 'short.yaml'
    # 1.5 s per motion: the sequencer republishes its reference every 0.5 s (wall), so the
    # recorder records it even when DDS matching is slow on a loaded machine
    seq_file.write_text('name: short\nhold_s: 1.5\nmotions_deg:\n  - [6, 6]\n  - [20, -10]\n')
    simtime = ('--ros-args', '-p', 'use_sim_time:=true')
    out = tmp_path / 'bag'
    rec = _start(ros_processes, out, use_sim_time=True)
    mine = ros_node.subscribe('/joint_states', JointState, QoSProfile(depth=5000), raw=True)
    # synchronous at real-time factor 1 (the default): uncapped lockstep outruns a Python
    # recorder on two cores (the recorder's docstring)
    sim = ros_processes.start(
        'gripper_sim', *simtime, '-p', 'pacing:=synchronous', '-p', 'initial_state:=scene'
    )
    # synchronous time stands still until the controller answers: start it only once the
    # recorder has found the simulator (as the demo should), so no state is published
    # before the recorder can match it
    ros_processes.wait_for_log(
        rec,
        r'/joint_states: 1 publisher\(s\) found '
        r'\((gripper_sim|node name not discovered yet)\)',
    )
    ros_processes.wait_for_log(sim, r'\]: gripper_sim: ')
    ros_node.spin_for(1.0)
    pid = ros_processes.start('pid_controller', *simtime)
    pred = ros_processes.start('pose_predictor', *simtime)
    for p in (pid, pred):
        ros_processes.wait_for_log(p, r'\]: (pid_controller|pose_predictor): ')
    seq = ros_processes.start('grasp_sequencer', *simtime, '-p', f'sequence:={seq_file}')
    ros_node.wait_for(
        lambda: not seq.running(),
        timeout=120,
        what='the sequencer to play its two motions and exit',
    )
    for p in (pid, pred, sim):  # stop the publishers first, then the recorder
        ros_processes.stop(p)
    ros_node.spin_for(0.5)
    ros_processes.kill(rec, signal.SIGINT)
    assert ros_processes.wait_for_exit(rec, 15.0) == 0, rec.describe()

    info = bags.bag_info(out)
    types = {t['name']: t['type'] for t in info['topics']}
    counts = {t['name']: t['count'] for t in info['topics']}
    # the offline bag's topics and types, and the PID's controller state
    assert types == RECORDED_TOPICS
    for topic in RECORDED_TOPICS:
        assert counts[topic] > 0, (topic, counts)
    data = bags.extract(out)
    js = data.topics['/joint_states']
    # every joint state once time runs (before that, the lockstep sim repeats its initial
    # state at t = 0 while DDS is still matching the subscribers, at its own pace for each)
    seen = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in mine]
    running = [t for t in seen if t > 0]
    assert len(running) > 900  # >= 1 s at 1 kHz
    missing = sorted(set(np.round(running, 6)) - set(np.round(js.t, 6)))
    assert not missing, (
        f'{len(missing)} joint states not in the bag, e.g. {missing[:5]} ... '
        f'{missing[-5:]}; {rec.stderr()[-2000:]}'
    )
    np.testing.assert_array_equal(js.t[js.t > 0], running)
    assert np.all(np.diff(js.t_bag) >= 0)
    # bag timestamps are receive times on simulated time: at or after the stamps, and
    # simulated, not wall time (which is ~1.8e9 s ahead); how far after depends on how far
    # behind the recorder fell on this host (its queue held seconds of states at load 19)
    lag = js.t_bag - js.t
    assert np.all(lag >= -1e-3) and np.median(lag) < 10.0, (lag.min(), np.median(lag))
    with open(out / f'{out.name}.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        n = sum(1 for _ in reader.iter_decoded_messages(topics=['/joint_states']))
    assert n == counts['/joint_states']


@pytest.mark.ros
def test_demo_record_yields_a_readable_bag(tmp_path):
    """``soft-gripper demo --record DIR`` (the nodes' demo starting bag_recorder)."""
    import subprocess
    import sys

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    seq_file = tmp_path / 'short.yaml'
    # 1.5 s per motion: the sequencer republishes its reference every 0.5 s (wall), so the
    # recorder records it even when DDS matching is slow on a loaded machine
    seq_file.write_text('name: short\nhold_s: 1.5\nmotions_deg:\n  - [6, 6]\n  - [20, -10]\n')
    out = tmp_path / 'demo_bag'
    proc = subprocess.run(
        [
            sys.executable,
            '-m',
            'soft_gripper.demo',
            '--record',
            str(out),
            '--sequence',
            str(seq_file),
            '--timeout',
            '120',
            '--log-dir',
            str(tmp_path / 'logs'),
        ],
        capture_output=True,
        text=True,
        timeout=180,
        start_new_session=True,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    info = bags.bag_info(out)
    assert info['complete'] and info['version'] == 9 and info['storage'] == 'mcap'
    counts = {t['name']: t['count'] for t in info['topics']}
    assert {t['name']: t['type'] for t in info['topics']} == RECORDED_TOPICS
    for topic in RECORDED_TOPICS:
        assert counts[topic] > 0, (topic, counts)
    assert counts['/joint_states'] > 900  # 1 s of simulated time at 1 kHz
    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert {
        t['topic_metadata']['name']: t['message_count'] for t in meta['topics_with_message_count']
    } == counts
    with open(out / meta['relative_file_paths'][0], 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        by_id = {c.id: c.topic for c in summary.channels.values()}
        assert {by_id[i]: n for i, n in summary.statistics.channel_message_counts.items()} == counts
        n = sum(1 for _ in reader.iter_decoded_messages(topics=['/object_pose/predicted']))
    assert n == counts['/object_pose/predicted']
    js = bags.extract(out, ['/joint_states']).topics['/joint_states']
    # stamps in simulated time (which runs on while the demo stops the nodes), not epoch
    assert 1.0 <= js.t[-1] < 60.0 and 1.0 <= js.t_bag[-1] < 60.0


def test_default_topics_cover_the_documented_ros2_bag_record_line():
    """docs/interfaces.md's ``ros2 bag record`` line and the recorder's defaults agree."""
    doc = (Path(__file__).resolve().parent.parent / 'docs' / 'interfaces.md').read_text()
    line = doc[doc.index('ros2 bag record') :]
    line = line[: line.index('```')].replace('\\\n', ' ')
    documented = {w for w in line.split() if w.startswith('/')}
    assert '/pid_controller/controller_state' in documented
    assert documented == set(RECORDED_TOPICS)


def test_rosbags_qos_converts_every_field_of_an_rclpy_profile():
    """An rclpy profile as the rosbags ``Qos`` the recorder writes, field by field against
    one built directly with rosbags; the contract's default QoS the same way."""
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy
    from rosbags import interfaces as ri

    from soft_gripper.nodes.bag_recorder import rosbags_qos

    profile = QoSProfile(
        history=HistoryPolicy.KEEP_ALL,
        depth=7,
        reliability=ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
        deadline=Duration(seconds=1, nanoseconds=500),
        lifespan=Duration(seconds=2),
        liveliness=LivelinessPolicy.MANUAL_BY_TOPIC,
        liveliness_lease_duration=Duration(nanoseconds=3),
        avoid_ros_namespace_conventions=True,
    )
    assert rosbags_qos(profile) == ri.Qos(
        ri.QosHistory.KEEP_ALL,
        7,
        ri.QosReliability.BEST_EFFORT,
        ri.QosDurability.TRANSIENT_LOCAL,
        ri.QosTime(1, 500),
        ri.QosTime(2, 0),
        ri.QosLiveliness.MANUAL_BY_TOPIC,
        ri.QosTime(0, 3),
        True,
    )
    # a duration beyond rmw's range: rmw's "infinite", as rosbag2 writes it
    forever = QoSProfile(depth=1, deadline=Duration(seconds=2**31))
    assert rosbags_qos(forever).deadline == ri.QosTime(2147483647, 4294967295)
    zero = ri.QosTime(0, 0)
    assert bags.qos_best_effort(3) == ri.Qos(
        ri.QosHistory.KEEP_LAST,
        3,
        ri.QosReliability.BEST_EFFORT,
        ri.QosDurability.VOLATILE,
        zero,
        zero,
        ri.QosLiveliness.AUTOMATIC,
        zero,
        False,
    )


def test_names_the_publishers_nodes():
    """The recorder's log names each topic's publishing nodes: endpoints with known node
    names (one in a namespace), one whose name the graph has not learnt yet (left out),
    a duplicate (named once); none known -> says so. An empty name list fails here."""
    from rclpy.topic_endpoint_info import TopicEndpointInfo

    def ep(name, ns='/'):
        return TopicEndpointInfo(
            node_name=name, node_namespace=ns, topic_type='sensor_msgs/msg/JointState'
        )

    assert (
        publisher_names(
            [
                ep('gripper_sim'),
                ep('cia402_driver', '/robot'),
                ep('_NODE_NAME_UNKNOWN_'),
                ep('gripper_sim'),
            ]
        )
        == '/robot/cia402_driver, gripper_sim'
    )
    assert publisher_names([ep('_NODE_NAME_UNKNOWN_')]) == 'node name not discovered yet'
    assert publisher_names([]) == 'node name not discovered yet'


def test_names_a_publisher_from_the_live_graph(ros_node):
    """The same with real endpoints: the test node's own publisher, whose node name its
    graph knows at once, is named as the recorder would log it."""
    pub = ros_node.publisher('/joint_states', JointState, 10)
    assert pub is not None
    name = ros_node.node.get_name()
    infos = []
    ros_node.wait_for(
        lambda: (
            infos.extend(ros_node.node.get_publishers_info_by_topic('/joint_states'))
            or any(i.node_name == name for i in infos)
        ),
        timeout=10,
        what='the test node in its own graph',
    )
    assert publisher_names(infos) == name
