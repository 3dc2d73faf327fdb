"""Helpers shared by the node tests: command lines, QoS, log parsing, parameter services."""

from __future__ import annotations

import math
import re
import signal
import struct
from typing import Dict, List

import numpy as np
from ros_harness import ros_args

#: Deep history for the test's own subscriptions: the test node spins in
#: bursts, and must not lose states published at up to 1 kHz meanwhile.
DEEP = 5000

JOINTS = ['right_finger_joint', 'left_finger_joint']

MOTION_RE = re.compile(
    r'^motion (\d+)/(\d+) start t=([-0-9.e+]+) s reference_deg (\S+) (\S+)$', re.MULTILINE
)
SUMMARY_RE = re.compile(
    r'^summary motion (\d+)/\d+ desired_deg (\S+) (\S+) reached_deg (\S+) (\S+) '
    r'error_deg (\S+) (\S+) settle_s (\S+)$',
    re.MULTILINE,
)


def deep_qos(best_effort: bool = False):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(
        depth=DEEP,
        reliability=(ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE),
    )


def motion_starts(text: str) -> List[tuple]:
    """``[(k, start_s, (deg1, deg2)), ...]`` from the sequencer's stdout."""
    return [
        (int(m.group(1)), float(m.group(3)), (float(m.group(4)), float(m.group(5))))
        for m in MOTION_RE.finditer(text)
    ]


def stamp_s(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def prediction_and_its_state(
    ros_node,
    preds,
    states,
    after_s=float('-inf'),
    timeout=60.0,
    what='a prediction and the joint state it was made from',
):
    """The latest prediction (stamp > ``after_s``) whose joint state this node also received.

    Bounded wait. The predictor answers states that the test's own subscription may not
    have (published before it matched, or before a ``clear()``): pairing on what both
    lists hold, not on the latest prediction, keeps the check about the predictor.
    Returns ``(prediction, joint_state)``.
    """
    found = []

    def pair():
        stamps = {stamp_s(s): s for s in states}
        for p in reversed(preds):
            t = stamp_s(p)
            if t <= after_s:
                break
            if t in stamps:
                found.append((p, stamps[t]))
                return True
        return False

    ros_node.wait_for(pair, timeout=timeout, what=what)
    return found[-1]


def by_stamp(msgs) -> Dict[float, object]:
    return {round(stamp_s(x), 6): x for x in msgs}


def planar(pose_msg):
    from soft_gripper.nodes.messages import pose_from_msg

    return np.array(pose_from_msg(pose_msg))


def set_parameters(ros_node, node_name: str, **values):
    """Call ``/<node>/set_parameters``; returns the list of SetParametersResult."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    req = SetParameters.Request()
    req.parameters = [
        Parameter(k.replace('__', '.'), value=v).to_parameter_msg() for k, v in values.items()
    ]
    return ros_node.call_service(SetParameters, f'/{node_name}/set_parameters', req).results


def get_parameters(ros_node, node_name: str, *names):
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python

    req = GetParameters.Request(names=list(names))
    res = ros_node.call_service(GetParameters, f'/{node_name}/get_parameters', req)
    return {n: parameter_value_to_python(v) for n, v in zip(names, res.values)}


def reference_msg(*rad):
    from std_msgs.msg import Float64MultiArray

    return Float64MultiArray(data=[float(v) for v in rad])


def deg(*d):
    return [math.radians(v) for v in d]


def start_sim(ros_processes, ros_node, **params):
    """``gripper_sim`` with ``params`` (:func:`ros_args`), started (its first log line seen),
    and this node's deep subscription to its ``/joint_states``: ``(process, states)``."""
    from sensor_msgs.msg import JointState

    sim = ros_processes.start('gripper_sim', *ros_args(**params))
    ros_processes.wait_for_log(sim, r'\]: gripper_sim: ')
    return sim, ros_node.subscribe('/joint_states', JointState, deep_qos())


def matched_publisher(ros_node, topic: str, msg_type=None):
    """A publisher on ``topic`` (``Float64MultiArray`` by default) once a node subscribes."""
    if msg_type is None:
        from std_msgs.msg import Float64MultiArray as msg_type
    pub = ros_node.publisher(topic, msg_type)
    ros_node.wait_for_subscribers(pub, 1)
    return pub


def keep_publishing_reference(ros_node, *rad, period_s: float = 0.2):
    """Publish the reference ``rad`` on ``/pid_controller/reference`` every ``period_s``
    from the time a controller subscribes; returns the timer."""
    ref = matched_publisher(ros_node, '/pid_controller/reference')
    return ros_node.node.create_timer(period_s, lambda: ref.publish(reference_msg(*rad)))


# --------------------------------------------------------------------------- a second reader
# A 1 kHz stream taken by the test's own subscription can lose samples in the test's
# process (the one the test itself loads: spinning in bursts, decoding, burners beside it)
# without the product having lost anything. A second reader in a process of its own, the
# product's bag_recorder, takes the same topics: a step one reader misses and the other
# has was published (the test's loss, counted and reported); a step neither has is what a
# test may fail on as the product's.


def cdr_stamp(raw: bytes) -> float:
    """The header stamp (s, rounded to 1 µs) of a serialized stamped message: the header
    comes first, after the 4-byte encapsulation (little-endian CDR, what DDS sends here)."""
    assert raw[:2] == b'\x00\x01', f'not little-endian CDR: {raw[:4]!r}'
    sec, nsec = struct.unpack_from('<iI', raw, 4)
    return round(sec + nsec * 1e-9, 6)


def missing_steps(stamps, t_last, period_s=0.001, t_first=None):
    """The stamps (s) of the steps from ``t_first`` (default: the first of ``stamps``) to
    ``t_last`` not among them."""
    k = np.unique(np.round(np.asarray(list(stamps), float) / period_s).astype(np.int64))
    if t_first is None:
        if not k.size:
            return np.array([t_last])
        t_first = k[0] * period_s
    k0 = int(round(t_first / period_s))
    return np.setdiff1d(np.arange(k0, int(round(t_last / period_s)) + 1), k) * period_s


def bag_messages(path) -> Dict[str, list]:
    """{topic: [raw CDR bytes, ...]} of a bag bag_recorder wrote (read with rosbags)."""
    from deps import require

    require('rosbags')
    from rosbags.rosbag2 import Reader

    out: Dict[str, list] = {}
    with Reader(path) as r:
        for conn, _, data in r.messages():
            out.setdefault(conn.topic, []).append(bytes(data))
    return out


class SecondReader:
    """``bag_recorder`` in its own process, recording ``topics`` into ``out_dir / 'bag'``.

    Start it before the stream starts; :meth:`stop` ends it with Ctrl-C (it writes what
    its subscriptions hold first) and returns ``{topic: {stamp: raw CDR}}``.
    """

    def __init__(self, ros_processes, out_dir, topics):
        self.ros_processes, self.path, self.topics = ros_processes, out_dir / 'bag', list(topics)
        self.proc = ros_processes.start(
            'bag_recorder',
            '--ros-args',
            '-p',
            f'output:={self.path}',
            '-p',
            'topics:=[' + ', '.join(f"'{t}'" for t in self.topics) + ']',
            '-p',
            'discovery_timeout_s:=5.0',
        )
        ros_processes.wait_for_log(self.proc, rf'recording {len(self.topics)} topic', timeout=60)

    def stop(self) -> Dict[str, dict]:
        self.ros_processes.kill(self.proc, signal.SIGINT)
        assert self.ros_processes.wait_for_exit(self.proc, 60) == 0, self.proc.describe()
        bag = bag_messages(self.path)
        return {t: {cdr_stamp(b): b for b in bag.get(t, [])} for t in self.topics}


def union_of_readers(mine: dict, theirs: dict, msg_type, t_last: float, what: str):
    """``{stamp: message}`` of every step either reader took, and the report line.

    ``mine``: the test's ``{stamp: message}``; ``theirs``: :meth:`SecondReader.stop`'s
    ``{stamp: raw}`` of the same topic (decoded only where the test has no message).
    Fails naming the steps up to ``t_last`` that neither reader received.
    """
    from rclpy.serialization import deserialize_message

    first = min(list(mine) + list(theirs) or [math.inf])
    test_side = missing_steps(mine, t_last, t_first=first)
    recorder_side = missing_steps(theirs, t_last, t_first=first)
    union = {k: deserialize_message(b, msg_type) for k, b in theirs.items() if k not in mine}
    union.update(mine)
    lost = missing_steps(union, t_last, t_first=first)
    line = (
        f'{what}: steps missed by the test reader / by bag_recorder / by both: '
        f'{len(test_side)} / {len(recorder_side)} / {len(lost)}'
    )
    assert not len(lost), (
        f'{what}: {len(lost)} steps that neither the test nor bag_recorder received (of what '
        f'the simulator must publish every step), e.g. {np.round(lost[:5], 6).tolist()} (the '
        f'test alone missed {len(test_side)}, the recorder alone {len(recorder_side)})'
    )
    return union, line
