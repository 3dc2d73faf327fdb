"""Recorded series of a grasp: joint states, commanded torques and a measured pose, from a bag.

What :mod:`soft_gripper.identify` fits the model to.  A bag as the package
writes it (``bag_recorder``, ``soft-gripper record``) or as ``ros2 bag record
-s mcap`` writes it holds

* ``/joint_states`` (``sensor_msgs/msg/JointState``): position (rad),
  velocity (rad/s) and effort (N·m) of ``right_finger_joint`` and
  ``left_finger_joint``, matched by name;
* ``/effort_controller/commands`` (``std_msgs/msg/Float64MultiArray``): the
  commanded torques (N·m), right then left (optional: a fit that needs them
  says so);
* a measured object pose (``geometry_msgs/msg/PoseStamped`` in frame
  ``gripper_base``): ``/object_pose/measured`` from a camera or motion capture
  on a real rig, ``/object_pose/simulated`` in a simulated bag.

Bad input gets a clear answer and nothing is dropped silently:
a missing topic is a :class:`SeriesError` naming it and listing the bag's
topics; joint names that are not the scene's are named; a pose in another
frame is refused naming the frame; a sample with a non-finite value is
skipped and counted (:attr:`RecordedSeries.skipped`); a bag cut short (the
recorder killed) is read to its last complete message
(:attr:`RecordedSeries.truncated` says so).

:func:`write_series` writes such a bag from arrays (the synthetic recordings
of the tests and the bench, with their noise).
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Dict, Mapping, Sequence, Union

import numpy as np

from .bags import _NS, FRAME_ID, JOINT_NAMES, BagError, _stamp, _yaw

__all__ = [
    'JOINT_TOPIC',
    'COMMAND_TOPIC',
    'MEASURED_POSE_TOPIC',
    'SIMULATED_POSE_TOPIC',
    'SeriesError',
    'RecordedSeries',
    'read_series',
    'write_series',
]

JOINT_TOPIC = '/joint_states'
COMMAND_TOPIC = '/effort_controller/commands'
MEASURED_POSE_TOPIC = '/object_pose/measured'
SIMULATED_POSE_TOPIC = '/object_pose/simulated'
_TYPES = {
    JOINT_TOPIC: 'sensor_msgs/msg/JointState',
    COMMAND_TOPIC: 'std_msgs/msg/Float64MultiArray',
}
_POSE_TYPE = 'geometry_msgs/msg/PoseStamped'


class SeriesError(BagError):
    """A bag cannot give the recorded series: which bag, which topic, what to do."""


@dataclass
class RecordedSeries:
    """The recorded channels of one bag, SI, time in seconds from the header stamps.

    Attributes
    ----------
    path : str
    t : ndarray, shape (n,)
        Joint-state stamps, s.
    position, velocity, effort : ndarray, shape (n, 2)
        Joint angle (rad), rate (rad/s), effort (N·m); columns right, left.
    t_cmd : ndarray, shape (m,)
    command : ndarray, shape (m, 2)
        Commanded torques, N·m (empty when the bag has none).
    t_pose : ndarray, shape (k,)
    pose : ndarray, shape (k, 3)
        Measured ``(x, y, theta)``, m and rad (empty when the bag has none).
    pose_topic : str
    skipped : dict of str to int
        Messages skipped per topic because a value was not finite.
    truncated : bool
        The bag ended inside a message (read up to the last complete one).
    """

    path: str
    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    t_cmd: np.ndarray
    command: np.ndarray
    t_pose: np.ndarray
    pose: np.ndarray
    pose_topic: str = MEASURED_POSE_TOPIC
    skipped: Dict[str, int] = field(default_factory=dict)
    truncated: bool = False

    @classmethod
    def from_channels(cls, path: str, channels: Mapping[str, np.ndarray]) -> RecordedSeries:
        """A series from a dict of channels.

        As :func:`soft_gripper.identify.synthetic.noisy_channels` gives them: ``t``,
        ``position``, ``velocity``, ``effort``, ``command``, ``t_pose``, ``pose``, and
        optionally ``t_cmd`` (the command's stamps; ``t`` when absent).

        Parameters
        ----------
        path : str
            What the series is called in messages (no file needs to exist).
        channels : mapping of str to ndarray
            Shapes as the attributes of this class.
        """
        c = channels
        t_cmd = c['t_cmd'] if 't_cmd' in c else c['t']
        return cls(
            path,
            c['t'],
            c['position'],
            c['velocity'],
            c['effort'],
            t_cmd,
            c['command'],
            c['t_pose'],
            c['pose'],
        )

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self.t) > 1 else 0.0

    def pose_at(self, t: np.ndarray) -> np.ndarray:
        """Measured pose linearly interpolated at times ``t`` (s), shape (len(t), 3)."""
        if not len(self.t_pose):
            raise SeriesError(f'{self.path}: no measured pose on {self.pose_topic}')
        return np.column_stack([np.interp(t, self.t_pose, self.pose[:, k]) for k in range(3)])


def _joint_row(path, msg, names) -> list:
    have = list(msg.name)
    missing = [n for n in names if n not in have]
    if missing:
        raise SeriesError(
            f'{path}: {JOINT_TOPIC} names the joints {have}, not the scene\'s '
            f'{list(names)} (missing {missing}); record the gripper\'s joints '
            f'under these names'
        )
    idx = [have.index(n) for n in names]
    row = []
    for fld in ('position', 'velocity', 'effort'):
        a = np.asarray(getattr(msg, fld), float)
        if len(a) < len(have):
            raise SeriesError(
                f'{path}: {JOINT_TOPIC} has {len(a)} {fld} values for '
                f'{len(have)} joints; the recorder must publish position, '
                f'velocity and effort'
            )
        row += [float(a[i]) for i in idx]
    return row


class _Cdr:
    """A little-endian CDR reader of the three recorded types (rosbags' general decoder
    costs ~150 µs a message; a recording holds tens of thousands)."""

    def __init__(self, raw):
        self.b = bytes(raw)
        if len(self.b) < 4 or self.b[1] != 1:
            raise ValueError('not little-endian CDR')
        self.o = 4
        self.spans = []  # (offset, count) of every float64 run read

    def _align(self, n):
        self.o += (-(self.o - 4)) % n

    def u32(self):
        self._align(4)
        (v,) = struct.unpack_from('<I', self.b, self.o)
        self.o += 4
        return v

    def string(self):
        n = self.u32()
        v = self.b[self.o : self.o + n - 1].decode()
        self.o += n
        return v

    def f64(self, n=1):
        self._align(8)
        self.spans.append((self.o, n))
        v = struct.unpack_from(f'<{n}d', self.b, self.o)
        self.o += 8 * n
        return v

    def f64_seq(self):
        return np.array(self.f64(self.u32()), float)

    def header(self):
        sec, nsec = self.u32(), self.u32()
        return SimpleNamespace(
            stamp=SimpleNamespace(sec=struct.unpack('<i', struct.pack('<I', sec))[0], nanosec=nsec),
            frame_id=self.string(),
        )

    def done(self):
        if self.o > len(self.b):
            raise ValueError('message shorter than its layout')


def _decode(raw, msgtype):
    """The fields :func:`read_series` uses, from one serialized message.

    Raises
    ------
    ValueError
        Not this layout (big-endian, another type, cut short).
    """
    try:
        return _decode_fields(raw, msgtype)[0]
    except (struct.error, UnicodeDecodeError) as e:
        raise ValueError(f'{msgtype}: {e}') from None


def _decode_fields(raw, msgtype):
    c = _Cdr(raw)
    if msgtype == 'sensor_msgs/msg/JointState':
        h = c.header()
        names = [c.string() for _ in range(c.u32())]
        msg = SimpleNamespace(
            header=h, name=names, position=c.f64_seq(), velocity=c.f64_seq(), effort=c.f64_seq()
        )
    elif msgtype == 'geometry_msgs/msg/PoseStamped':
        h = c.header()
        x, y, z, qx, qy, qz, qw = c.f64(7)
        msg = SimpleNamespace(
            header=h,
            pose=SimpleNamespace(
                position=SimpleNamespace(x=x, y=y, z=z),
                orientation=SimpleNamespace(x=qx, y=qy, z=qz, w=qw),
            ),
        )
    elif msgtype == 'std_msgs/msg/Float64MultiArray':
        for _ in range(c.u32()):  # layout.dim: label, size, stride
            c.string()
            c.u32()
            c.u32()
        c.u32()  # layout.data_offset
        msg = SimpleNamespace(data=c.f64_seq())
    else:
        raise ValueError(msgtype)
    c.done()
    return msg, c.spans


def _bulk(msgtype, raws):
    """All messages of one topic at once, when they share one layout.

    Returns ``(first message, float runs, stamps)`` -- ``runs[k]`` the (n, count)
    array of the first message's k-th float64 run across all messages, stamps (n,)
    in s (None for an unstamped type) -- or None when the messages differ in
    anything but their stamps and float values (then each is decoded alone).
    """
    if not raws or len({len(r) for r in raws}) != 1:
        return None
    try:
        first, spans = _decode_fields(raws[0], msgtype)
    except (ValueError, struct.error, UnicodeDecodeError):
        return None
    n, L = len(raws), len(raws[0])
    A = np.frombuffer(b''.join(raws), np.uint8).reshape(n, L)
    fixed = np.ones(L, bool)
    stamped = msgtype != 'std_msgs/msg/Float64MultiArray'
    if stamped:
        fixed[4:12] = False
    for off, cnt in spans:
        fixed[off : off + 8 * cnt] = False
    if not np.array_equal(A[:, fixed], np.broadcast_to(A[0, fixed], (n, int(fixed.sum())))):
        return None
    runs = [np.ascontiguousarray(A[:, off : off + 8 * cnt]).view('<f8') for off, cnt in spans]
    stamps = None
    if stamped:
        sec = np.ascontiguousarray(A[:, 4:8]).view('<i4')[:, 0].astype(float)
        nsec = np.ascontiguousarray(A[:, 8:12]).view('<u4')[:, 0].astype(float)
        stamps = sec + nsec * 1e-9
    return first, runs, stamps


def _one(ts, raw, msgtype):
    """One message: the little-endian reader, else rosbags' general decoder, else None."""
    try:
        return _decode(raw, msgtype)
    except Exception:  # not the plain little-endian layout: the general decoder
        try:
            return ts.deserialize_cdr(raw, msgtype)
        except Exception:
            return None


def _check_frame(path, topic, msg, frame):
    if msg.header.frame_id != frame:
        raise SeriesError(
            f'{path}: {topic} is in frame {msg.header.frame_id!r}, not '
            f'{frame!r}; transform the measured pose into {frame} before '
            f'recording'
        )


def _check_command(path, n, t_ns):
    if n != 2:
        raise SeriesError(
            f'{path}: {COMMAND_TOPIC} carries {n} values at '
            f't = {t_ns / _NS:.6f} s; expected 2 (right, left)'
        )


def _row(path, topic, msg, t_ns, joint_names, frame) -> list:
    """One sample's row: (stamp, values...) of the topic's kind."""
    if topic == JOINT_TOPIC:
        return [_stamp(msg.header)] + _joint_row(path, msg, joint_names)
    if topic == COMMAND_TOPIC:
        _check_command(path, len(msg.data), t_ns)
        return [t_ns / _NS] + [float(v) for v in msg.data]
    _check_frame(path, topic, msg, frame)
    p = msg.pose
    return [_stamp(msg.header), p.position.x, p.position.y, _yaw(p.orientation)]


def _bulk_rows(path, topic, fast, msgs, joint_names, frame) -> np.ndarray:
    """The rows of a topic decoded at once by :func:`_bulk` (same checks as :func:`_row`)."""
    first, runs, stamps = fast
    if topic == JOINT_TOPIC:
        _joint_row(path, first, joint_names)  # the names and lengths, checked once
        idx = [list(first.name).index(n) for n in joint_names]
        return np.column_stack([stamps] + [runs[k][:, idx] for k in range(3)])
    if topic == COMMAND_TOPIC:
        _check_command(path, len(first.data), msgs[0][0])
        t = np.array([m[0] for m in msgs], float) / _NS
        return np.column_stack([t, runs[0]])
    _check_frame(path, topic, first, frame)
    P = runs[0]
    yaw = [_yaw(SimpleNamespace(x=q[0], y=q[1], z=q[2], w=q[3])) for q in P[:, 3:7]]
    return np.column_stack([stamps, P[:, 0], P[:, 1], yaw])


class _Source:
    """The messages of a bag: through rosbags, or, for an MCAP file without its end (the
    recorder killed before closing it), by a linear scan with the ``mcap`` stream reader
    up to the last complete chunk (``truncated`` then says so)."""

    def __init__(self, path: Path):
        from rosbags.rosbag2 import Reader

        self.path, self.truncated, self._reader = path, False, None
        try:
            r = Reader(path)
            r.open()
            self._reader = r
            self.topics = {c.topic: c.msgtype for c in r.connections}
            return
        except Exception as e:  # rosbags raises several types; name the bag
            first = e
        files = sorted(path.glob('*.mcap')) if path.is_dir() else []
        if len(files) != 1:
            raise SeriesError(f'cannot open bag {str(path)!r}: {first}') from None
        self._file = files[0]
        self.topics = {}
        self._records = list(self._scan())
        if not self.topics:
            raise SeriesError(
                f'cannot open bag {str(path)!r}: {first} (and no complete '
                f'message in {self._file.name})'
            ) from None

    def _scan(self):
        from mcap.records import Channel, Message, Schema
        from mcap.stream_reader import StreamReader

        schemas, channels = {}, {}
        with open(self._file, 'rb') as fh:
            try:
                for rec in StreamReader(fh).records:
                    if isinstance(rec, Schema):
                        schemas[rec.id] = rec.name
                    elif isinstance(rec, Channel):
                        channels[rec.id] = (rec.topic, schemas.get(rec.schema_id, ''))
                        self.topics[rec.topic] = schemas.get(rec.schema_id, '')
                    elif isinstance(rec, Message) and rec.channel_id in channels:
                        topic, tp = channels[rec.channel_id]
                        yield topic, tp, rec.log_time, rec.data
            except Exception:  # the end of what was written: a cut chunk or record
                self.truncated = True

    def messages(self, topics):
        if self._reader is None:
            return (m for m in self._records if m[0] in topics)
        return self._read(topics)

    def _read(self, topics):
        conns = [c for c in self._reader.connections if c.topic in topics]
        if not conns:
            return
        try:
            for c, t, raw in self._reader.messages(connections=conns):
                yield c.topic, c.msgtype, t, raw
        except Exception:  # a chunk cut by a killed recorder: stop there
            self.truncated = True

    def close(self):
        if self._reader is not None:
            self._reader.close()


def read_series(
    path: Union[str, os.PathLike],
    *,
    pose_topic: str = MEASURED_POSE_TOPIC,
    require_pose: bool = True,
    require_command: bool = False,
    joint_names: Sequence[str] = JOINT_NAMES,
    frame: str = FRAME_ID,
) -> RecordedSeries:
    """Read the recorded channels of a bag (see the module docstring).

    Parameters
    ----------
    path : path-like
        The bag directory.
    pose_topic : str
        Topic of the measured pose (``/object_pose/simulated`` for a simulated bag).
    require_pose, require_command : bool
        Refuse a bag without that topic (or without a finite message on it).
    joint_names : sequence of str
        The scene's joints, right then left.
    frame : str
        The frame every pose must be in.

    Raises
    ------
    SeriesError
        Naming the bag and the topic, listing the bag's topics.
    """
    from .bags import typestore

    path = Path(path)
    if not path.exists():
        raise SeriesError(f'bag {str(path)!r} does not exist')
    source = _Source(path)
    ts = typestore()
    want = {
        JOINT_TOPIC: _TYPES[JOINT_TOPIC],
        COMMAND_TOPIC: _TYPES[COMMAND_TOPIC],
        pose_topic: _POSE_TYPE,
    }
    rows: Dict[str, list] = {k: [] for k in want}
    skipped = {k: 0 for k in want}
    try:
        present = source.topics
        listing = sorted(f'{k} ({v})' for k, v in present.items())
        needed = (
            [JOINT_TOPIC]
            + ([pose_topic] if require_pose else [])
            + ([COMMAND_TOPIC] if require_command else [])
        )
        for topic in needed:
            if topic not in present:
                hint = (
                    ' (a simulated bag: --pose-topic /object_pose/simulated)'
                    if topic == MEASURED_POSE_TOPIC and SIMULATED_POSE_TOPIC in present
                    else ''
                )
                raise SeriesError(
                    f'{path}: no topic {topic}{hint}; the bag has '
                    f'{", ".join(listing) or "no topics"}'
                )
        for topic, tp in want.items():
            if topic in present and present[topic] != tp:
                raise SeriesError(f'{path}: {topic} is {present[topic]}, expected {tp}')
        per_topic: Dict[str, list] = {k: [] for k in want}
        for topic, _msgtype, t_ns, raw in source.messages(set(want)):
            per_topic[topic].append((t_ns, bytes(raw)))
        for topic, msgs in per_topic.items():
            fast = _bulk(want[topic], [m[1] for m in msgs])
            if fast is not None:
                rows[topic] = _bulk_rows(path, topic, fast, msgs, joint_names, frame)
                continue
            for t_ns, raw in msgs:
                msg = _one(ts, raw, want[topic])
                if msg is None:  # a message cut by a killed recorder: stop there
                    source.truncated = True
                    break
                rows[topic].append(_row(path, topic, msg, t_ns, joint_names, frame))
        for topic in want:
            a = np.array(rows[topic], float).reshape(
                -1, 7 if topic == JOINT_TOPIC else (3 if topic == COMMAND_TOPIC else 4)
            )
            ok = np.all(np.isfinite(a), axis=1)
            skipped[topic] = int(np.sum(~ok))
            rows[topic] = a[ok]
    finally:
        source.close()
    truncated = source.truncated

    def arr(topic, k):
        a = rows[topic].reshape(-1, k)
        return a[np.argsort(a[:, 0], kind='stable')]

    J, C, P = arr(JOINT_TOPIC, 7), arr(COMMAND_TOPIC, 3), arr(pose_topic, 4)
    for topic, a, req in (
        (JOINT_TOPIC, J, True),
        (pose_topic, P, require_pose),
        (COMMAND_TOPIC, C, require_command),
    ):
        if req and len(a) == 0:
            raise SeriesError(
                f'{path}: {topic} has no message with finite values '
                f'({skipped[topic]} skipped as non-finite)'
            )
    return RecordedSeries(
        str(path),
        J[:, 0],
        J[:, 1:3],
        J[:, 3:5],
        J[:, 5:7],
        C[:, 0],
        C[:, 1:],
        P[:, 0],
        P[:, 1:],
        pose_topic,
        {k: v for k, v in skipped.items() if v},
        truncated,
    )


def write_series(
    path: Union[str, os.PathLike],
    t,
    position,
    velocity,
    effort,
    *,
    t_pose=None,
    pose=None,
    command=None,
    pose_topic: str = MEASURED_POSE_TOPIC,
    frame: str = FRAME_ID,
    overwrite: bool = False,
    joint_names: Sequence[str] = JOINT_NAMES,
    chunk_bytes: int = 1024 * 1024,
) -> Dict[str, int]:
    """Write recorded channels as a rosbag2 MCAP bag (the inverse of :func:`read_series`).

    Parameters
    ----------
    t : array, shape (n,)
        Joint-state stamps, s.
    position, velocity, effort : array, shape (n, 2)
    t_pose, pose : array, shape (k,) and (k, 3), optional
    command : array, shape (n, 2), optional
        Commanded torques at the joint-state stamps.

    Returns
    -------
    dict of str to int
        Messages written per topic.
    """
    from .bags import BagWriter, default_qos, float64_array_cdr, joint_state_cdr, pose_cdr

    msgs = []
    t = np.asarray(t, float)
    for k, tt in enumerate(t):
        msgs.append(
            (
                tt,
                0,
                JOINT_TOPIC,
                joint_state_cdr(tt, position[k], velocity[k], effort[k], joint_names),
            )
        )
        if command is not None:
            msgs.append((tt, 1, COMMAND_TOPIC, float64_array_cdr(command[k])))
    if pose is not None:
        for tt, (x, y, th) in zip(np.asarray(t_pose, float), np.asarray(pose, float)):
            msgs.append((tt, 2, pose_topic, pose_cdr(tt, x, y, th, frame)))
    msgs.sort(key=lambda m: (m[0], m[1]))
    with BagWriter(
        path,
        overwrite=overwrite,
        chunk_bytes=chunk_bytes,
        custom_data={'soft_gripper.source': 'write_series'},
    ) as bag:
        bag.add_topic(JOINT_TOPIC, _TYPES[JOINT_TOPIC], [default_qos(JOINT_TOPIC)])
        if command is not None:
            bag.add_topic(COMMAND_TOPIC, _TYPES[COMMAND_TOPIC], [default_qos(COMMAND_TOPIC)])
        if pose is not None:
            bag.add_topic(pose_topic, _POSE_TYPE, [default_qos(pose_topic)])
        for tt, _, topic, data in msgs:
            bag.write(topic, int(round(tt * _NS)), data)
        return bag.counts()
