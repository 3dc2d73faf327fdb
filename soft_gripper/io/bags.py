"""rosbag2 bags (MCAP storage, metadata version 9): writing, reading, inspecting.

Everything here uses the `rosbags <https://gitlab.com/ternaris/rosbags>`_
library and none of rclpy, so offline recording, ``bag-info`` and plotting
work in a pip install without ROS. The bags are ordinary rosbag2 bags: a
directory holding ``metadata.yaml`` (version 9) and one ``.mcap`` file with
the ``ros2`` profile, readable by ``ros2 bag``, Foxglove and ``rosbags``.

Writing
-------
:class:`BagWriter` wraps :class:`rosbags.rosbag2.Writer` and keeps the bag
readable at every moment, not only after :meth:`BagWriter.close`: every
:meth:`BagWriter.flush` (the recorder calls it on a wall-clock period, and
whenever a chunk exceeds ``chunk_bytes``) writes the pending MCAP chunk and
its message indexes followed by a provisional end of file (an MCAP
*DataEnd* record and a *Footer* without summary), in one ``pwrite`` at the
end of the data, and replaces ``metadata.yaml`` atomically (write + rename)
with one listing what has been flushed. A process killed at any moment
(SIGKILL, power loss of the process) therefore leaves a bag whose data up to
the last flush are readable by ``rosbags`` (which scans an MCAP file
without summary) and by Foxglove's ``mcap`` reader. :meth:`BagWriter.close`
replaces the provisional end by rosbags' summary section (chunk indexes,
statistics, embedded metadata) and writes the final ``metadata.yaml``.

Because a file without summary is read by a linear scan that requires
non-decreasing timestamps, :meth:`BagWriter.write` clamps a timestamp that
goes backwards to the previous one (this happens only if the recording
clock is reset, e.g. simulated time restarted).

The CDR serialisers (:func:`clock_cdr`, :func:`joint_state_cdr`, ...) use
rosbags' ROS 2 Jazzy typestore.  Writing the bag of an offline
:func:`simulate` run (simulate, predict, serialise) is
:mod:`soft_gripper.io.offline_record`; this module is only the format.

Reading
-------
:func:`bag_info` summarises a bag like ``ros2 bag info``;
:func:`read_messages` yields deserialized messages; :func:`extract` turns
every known topic into numpy arrays (:class:`BagData`), which the plots
use, so the plotted data are exactly the bag's data.
"""

from __future__ import annotations

import io
import math
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterable, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np

__all__ = [
    'CONTRACT_TOPICS',
    'DEFAULT_TOPICS',
    'JOINT_NAMES',
    'FRAME_ID',
    'ROS_DISTRO',
    'BagError',
    'BagWriter',
    'typestore',
    'qos_reliable',
    'rosbags_qos_of',
    'qos_best_effort',
    'default_qos',
    'prepare_output',
    'bag_info',
    'format_bag_info',
    'read_messages',
    'extract',
    'BagData',
    'TopicSeries',
]

#: The topic contract (docs/interfaces.md): topic -> ROS 2 message type.
CONTRACT_TOPICS: Dict[str, str] = {
    '/joint_states': 'sensor_msgs/msg/JointState',
    '/pid_controller/reference': 'std_msgs/msg/Float64MultiArray',
    '/effort_controller/commands': 'std_msgs/msg/Float64MultiArray',
    '/object_pose/predicted': 'geometry_msgs/msg/PoseStamped',
    '/object_pose/simulated': 'geometry_msgs/msg/PoseStamped',
    '/fingertip/right/wrench': 'geometry_msgs/msg/WrenchStamped',
    '/fingertip/left/wrench': 'geometry_msgs/msg/WrenchStamped',
    '/clock': 'rosgraph_msgs/msg/Clock',
}
#: What ``bag_recorder`` and ``record`` write by default.
DEFAULT_TOPICS: Tuple[str, ...] = tuple(CONTRACT_TOPICS)
#: Topics published best effort by the contract (everything else is reliable).
BEST_EFFORT_TOPICS = frozenset({'/clock'})
JOINT_NAMES = ('right_finger_joint', 'left_finger_joint')
FRAME_ID = 'gripper_base'
ROS_DISTRO = 'jazzy'
STORAGE = 'mcap'
VERSION = 9

_NS = 1_000_000_000
#: Flush a chunk once it holds this many bytes (rosbags' own limit is 1 MiB).
DEFAULT_CHUNK_BYTES = 256 * 1024


class BagError(RuntimeError):
    """A bag cannot be written or read; the message says which and why."""


# --------------------------------------------------------------------------- typestore / QoS

_TYPESTORE = None


def typestore():
    """rosbags' typestore of ROS 2 Jazzy (cached)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        from rosbags.typesys import Stores, get_typestore

        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


def rosbags_qos_of(
    reliability: str,
    depth: int = 10,
    durability: str = 'VOLATILE',
    *,
    history: str = 'KEEP_LAST',
    liveliness: str = 'AUTOMATIC',
    deadline: Tuple[int, int] = (0, 0),
    lifespan: Tuple[int, int] = (0, 0),
    liveliness_lease: Tuple[int, int] = (0, 0),
    avoid_ros_namespace_conventions: bool = False,
):
    """A rosbags ``Qos`` (for ``offered_qos_profiles``) from the policies' names.

    Parameters
    ----------
    reliability, durability, history, liveliness : str
        Policy names as rclpy's enums and rosbags spell them (``'RELIABLE'``,
        ``'TRANSIENT_LOCAL'``, ...); a name rosbags does not know, or None, is its ``UNKNOWN``.
    depth : int
        History depth.
    deadline, lifespan, liveliness_lease : (int, int)
        Durations as ``(sec, nsec)``; ``(0, 0)``: none.
    avoid_ros_namespace_conventions : bool
    """
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    def policy(cls, name):
        return cls.__members__.get(name, cls.UNKNOWN)

    return Qos(
        policy(QosHistory, history),
        int(depth),
        policy(QosReliability, reliability),
        policy(QosDurability, durability),
        QosTime(*deadline),
        QosTime(*lifespan),
        policy(QosLiveliness, liveliness),
        QosTime(*liveliness_lease),
        bool(avoid_ros_namespace_conventions),
    )


def qos_reliable(depth: int = 10):
    """rosbags ``Qos``: reliable, volatile, keep last ``depth``."""
    return rosbags_qos_of('RELIABLE', depth)


def qos_best_effort(depth: int = 10):
    """rosbags ``Qos``: best effort, volatile, keep last ``depth`` (``/clock``)."""
    return rosbags_qos_of('BEST_EFFORT', depth)


def default_qos(topic: str):
    """The contract's offered QoS of ``topic`` as a rosbags ``Qos``."""
    return qos_best_effort() if topic in BEST_EFFORT_TOPICS else qos_reliable()


# --------------------------------------------------------------------------- output directory


def prepare_output(path: Union[str, os.PathLike], overwrite: bool = False) -> Path:
    """Check that a bag can be created at ``path``; with ``overwrite``, delete an old bag.

    Raises
    ------
    BagError
        ``path`` exists and ``overwrite`` is false, or ``path`` exists and is
        not a bag directory (only ``metadata.yaml``, ``*.mcap``, ``*.db3``
        and ``*.tmp`` files) so that deleting it could lose other data.
    """
    path = Path(path)
    if not path.exists() and not path.is_symlink():
        return path
    if not overwrite:
        raise BagError(
            f'bag output {str(path)!r} exists already; refusing to overwrite it '
            f'(remove it, choose another directory, or ask for overwrite)'
        )
    if not path.is_dir():
        raise BagError(f'bag output {str(path)!r} exists and is not a directory; not deleting it')
    foreign = [
        p.name
        for p in path.iterdir()
        if not (
            p.is_file()
            and (
                p.name in ('metadata.yaml', 'metadata.yaml.tmp')
                or p.suffix in ('.mcap', '.db3', '.tmp')
            )
        )
    ]
    if foreign:
        raise BagError(
            f'bag output {str(path)!r} exists and does not look like a bag '
            f'(it holds {sorted(foreign)[:5]}); not deleting it'
        )
    shutil.rmtree(path)
    return path


# --------------------------------------------------------------------------- writer


class _StagedBytes(io.BytesIO):
    """In-memory stand-in for the MCAP file: ``tell()`` reports file offsets.

    rosbags' MCAP storage writes chunks and message indexes to ``self.bio``
    and records ``bio.tell()`` as their file offsets; staging them here lets
    :class:`BagWriter` put each flush on disk with a single ``pwrite``.
    """

    def __init__(self, base: int) -> None:
        super().__init__()
        self.base = base

    def tell(self) -> int:  # noqa: D102 - see class docstring
        return self.base + super().tell()


def _provisional_end() -> bytes:
    """MCAP DataEnd + Footer (no summary) + magic: makes the file so far a valid MCAP."""
    data_end = b'\x0f' + (4).to_bytes(8, 'little') + (0).to_bytes(4, 'little')
    footer = b'\x02' + (20).to_bytes(8, 'little') + bytes(20)
    return data_end + footer + b'\x89MCAP0\r\n'


class BagWriter:
    """A rosbag2 bag (MCAP, metadata v9) that stays readable after a crash.

    Parameters
    ----------
    path : path-like
        The bag directory to create.
    overwrite : bool
        Delete an existing bag at ``path`` first (see :func:`prepare_output`);
        otherwise an existing ``path`` is refused with :class:`BagError`.
    chunk_bytes : int
        A chunk is flushed as soon as it holds this many bytes.
    custom_data : dict of str to str, optional
        Stored in ``metadata.yaml``'s ``custom_data``.

    Use as a context manager, or call :meth:`open` and :meth:`close`.
    """

    def __init__(
        self,
        path: Union[str, os.PathLike],
        *,
        overwrite: bool = False,
        chunk_bytes: int = DEFAULT_CHUNK_BYTES,
        custom_data: Optional[Dict[str, str]] = None,
    ) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.path = prepare_output(path, overwrite)
        self.chunk_bytes = int(chunk_bytes)
        self._writer = Writer(self.path, version=VERSION, storage_plugin=StoragePlugin.MCAP)
        for k, v in (custom_data or {}).items():
            self._writer.set_custom_data(str(k), str(v))
        self._connections: Dict[str, object] = {}
        self._file = None
        self._staged: Optional[_StagedBytes] = None
        self._last_ts = 0
        self._flushed_counts: Dict[int, int] = {}
        self._flushed_range = (2**63 - 1, 0)
        self.closed = False

    # -- life cycle ------------------------------------------------------------

    def open(self) -> 'BagWriter':
        """Create the directory, the MCAP file and a provisional ``metadata.yaml``."""
        from rosbags.rosbag2 import WriterError

        try:
            self._writer.open()
        except WriterError as e:
            raise BagError(str(e)) from None
        storage = self._writer.storage
        self._file = storage.bio
        self._file.flush()
        self._staged = _StagedBytes(self._file.tell())
        storage.bio = self._staged
        os.pwrite(self._file.fileno(), _provisional_end(), self._staged.base)
        self._write_metadata()
        return self

    def __enter__(self) -> 'BagWriter':
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def storage_file(self) -> Path:
        """The ``.mcap`` file inside the bag directory."""
        return self.path / f'{self.path.name}.mcap'

    # -- topics and messages ---------------------------------------------------

    def add_topic(
        self,
        topic: str,
        msgtype: str,
        qos: Sequence = (),
        *,
        msgdef: Optional[str] = None,
        rihs01: Optional[str] = None,
    ):
        """Register ``topic`` of ``msgtype`` (e.g. ``sensor_msgs/msg/JointState``).

        The message definition and type hash come from the Jazzy typestore
        unless given. ``qos`` is a sequence of rosbags ``Qos``: the profiles
        offered by the publishers, stored as rosbag2 does.

        Raises
        ------
        BagError
            The topic is already registered, or the type is unknown.
        """
        if topic in self._connections:
            raise BagError(f'topic {topic} is already in the bag')
        ts = typestore() if (msgdef is None or rihs01 is None) else None
        if ts is not None and msgtype not in ts.types:
            raise BagError(
                f'message type {msgtype!r} of {topic} is not in the ROS 2 Jazzy '
                f'typestore; register it or pass msgdef and rihs01'
            )
        conn = self._writer.add_connection(
            topic,
            msgtype,
            typestore=ts,
            msgdef=msgdef,
            rihs01=rihs01,
            offered_qos_profiles=list(qos),
        )
        self._connections[topic] = conn
        return conn

    def has_topic(self, topic: str) -> bool:
        return topic in self._connections

    @property
    def topics(self) -> List[str]:
        return list(self._connections)

    def write(self, topic: str, timestamp_ns: int, data: Union[bytes, memoryview]) -> None:
        """Write one serialized (CDR) message, unchanged, at ``timestamp_ns``."""
        ts = int(timestamp_ns)
        if ts < self._last_ts:
            ts = self._last_ts
        self._last_ts = ts
        self._writer.write(self._connections[topic], ts, data)
        if self._writer.storage.chunk.bio.tell() >= self.chunk_bytes:
            self.flush()

    def counts(self) -> Dict[str, int]:
        """Messages written so far per topic."""
        return {t: self._writer.counts[c.id] for t, c in self._connections.items()}

    # -- durability ------------------------------------------------------------

    def flush(self) -> None:
        """Put everything written so far on disk as a readable bag (see module doc)."""
        if self.closed or self._staged is None:
            return
        storage = self._writer.storage
        if storage.chunk.bio.tell():
            storage.close_chunk()
        data = self._staged.getvalue()
        if data:
            base = self._staged.base
            os.pwrite(self._file.fileno(), data + _provisional_end(), base)
            self._staged = _StagedBytes(base + len(data))
            storage.bio = self._staged
            self._flushed_counts = dict(self._writer.counts)
            self._flushed_range = (storage.message_start_time, storage.message_end_time)
        self._write_metadata()

    def _write_metadata(self) -> None:
        """Atomically replace ``metadata.yaml`` with the provisional one."""
        from rosbags.rosbag2.metadata import dump_qos_v9
        from ruamel.yaml import YAML

        w = self._writer
        count = sum(self._flushed_counts.values())
        start, end = self._flushed_range
        if not count:
            start, end = 0, 0
        duration = max(0, end - start)
        info = {
            'version': VERSION,
            'storage_identifier': STORAGE,
            'relative_file_paths': [self.storage_file.name],
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': [
                {
                    'topic_metadata': {
                        'name': c.topic,
                        'type': c.msgtype,
                        'serialization_format': c.ext.serialization_format,
                        'offered_qos_profiles': dump_qos_v9(c.ext.offered_qos_profiles),
                        'type_description_hash': c.digest,
                    },
                    'message_count': self._flushed_counts.get(c.id, 0),
                }
                for c in w.connections
            ],
            'compression_format': '',
            'compression_mode': '',
            'files': [
                {
                    'path': self.storage_file.name,
                    'starting_time': {'nanoseconds_since_epoch': start},
                    'duration': {'nanoseconds': duration},
                    'message_count': count,
                }
            ],
            'custom_data': {**w.custom_data, 'soft_gripper.complete': 'false'},
            'ros_distro': ROS_DISTRO,
        }
        yaml = YAML(typ='safe')
        yaml.default_flow_style = False
        buf = io.StringIO()
        yaml.dump({'rosbag2_bagfile_information': info}, buf)
        tmp = self.path / 'metadata.yaml.tmp'
        tmp.write_text(buf.getvalue(), 'utf8')
        tmp.replace(self.path / 'metadata.yaml')

    def close(self) -> None:
        """Write the MCAP summary and the final ``metadata.yaml``. Safe to call twice."""
        if self.closed or self._staged is None:
            self.closed = True
            return
        self.flush()
        storage = self._writer.storage
        storage.bio = self._file
        self._file.seek(self._staged.base)
        self._file.truncate()
        self._writer.set_custom_data('soft_gripper.complete', 'true')
        self._writer.close()
        self._patch_final_metadata()
        self.closed = True

    def _patch_final_metadata(self) -> None:
        """rosbags writes ``ros_distro: rosbags``; record the distro the types are from."""
        meta = self.path / 'metadata.yaml'
        text = meta.read_text('utf8')
        text = text.replace('ros_distro: rosbags', f'ros_distro: {ROS_DISTRO}')
        tmp = self.path / 'metadata.yaml.tmp'
        tmp.write_text(text, 'utf8')
        tmp.replace(meta)


# --------------------------------------------------------------------------- offline recording


def _time_obj(seconds: float):
    T = typestore().types['builtin_interfaces/msg/Time']
    sec, nsec = divmod(int(round(float(seconds) * _NS)), _NS)
    return T(sec=sec, nanosec=nsec)


def _header(seconds: float, frame: str = ''):
    H = typestore().types['std_msgs/msg/Header']
    return H(stamp=_time_obj(seconds), frame_id=frame)


def clock_cdr(t: float) -> memoryview:
    """``rosgraph_msgs/msg/Clock`` for simulated time ``t`` (s), serialized."""
    ts = typestore()
    return ts.serialize_cdr(
        ts.types['rosgraph_msgs/msg/Clock'](clock=_time_obj(t)), 'rosgraph_msgs/msg/Clock'
    )


def joint_state_cdr(t: float, position, velocity, effort, names=JOINT_NAMES) -> memoryview:
    """``sensor_msgs/msg/JointState`` as ``gripper_sim`` publishes it, serialized."""
    ts = typestore()
    msg = ts.types['sensor_msgs/msg/JointState'](
        header=_header(t),
        name=list(names),
        position=np.asarray(position, np.float64),
        velocity=np.asarray(velocity, np.float64),
        effort=np.asarray(effort, np.float64),
    )
    return ts.serialize_cdr(msg, 'sensor_msgs/msg/JointState')


def float64_array_cdr(values) -> memoryview:
    """``std_msgs/msg/Float64MultiArray`` with an empty layout, serialized."""
    ts = typestore()
    L = ts.types['std_msgs/msg/MultiArrayLayout']
    msg = ts.types['std_msgs/msg/Float64MultiArray'](
        layout=L(dim=[], data_offset=0), data=np.asarray(values, np.float64).reshape(-1)
    )
    return ts.serialize_cdr(msg, 'std_msgs/msg/Float64MultiArray')


def pose_cdr(t: float, x: float, y: float, theta: float, frame: str = FRAME_ID) -> memoryview:
    """Planar ``geometry_msgs/msg/PoseStamped`` (yaw about z), serialized."""
    ts = typestore()
    tp = ts.types
    pose = tp['geometry_msgs/msg/Pose'](
        position=tp['geometry_msgs/msg/Point'](x=float(x), y=float(y), z=0.0),
        orientation=tp['geometry_msgs/msg/Quaternion'](
            x=0.0, y=0.0, z=math.sin(0.5 * theta), w=math.cos(0.5 * theta)
        ),
    )
    msg = tp['geometry_msgs/msg/PoseStamped'](header=_header(t, frame), pose=pose)
    return ts.serialize_cdr(msg, 'geometry_msgs/msg/PoseStamped')


def wrench_cdr(t: float, fx: float, fy: float, tz: float, frame: str = FRAME_ID) -> memoryview:
    """Planar ``geometry_msgs/msg/WrenchStamped``, serialized."""
    ts = typestore()
    tp = ts.types
    V = tp['geometry_msgs/msg/Vector3']
    w = tp['geometry_msgs/msg/Wrench'](
        force=V(x=float(fx), y=float(fy), z=0.0), torque=V(x=0.0, y=0.0, z=float(tz))
    )
    msg = tp['geometry_msgs/msg/WrenchStamped'](header=_header(t, frame), wrench=w)
    return ts.serialize_cdr(msg, 'geometry_msgs/msg/WrenchStamped')


# --------------------------------------------------------------------------- reading


def _reader(path):
    from rosbags.rosbag2 import Reader

    path = Path(path)
    if not path.exists():
        raise BagError(f'bag {str(path)!r} does not exist')
    try:
        r = Reader(path)
        r.open()
    except Exception as e:  # rosbags raises several types; say which bag
        raise BagError(f'cannot open bag {str(path)!r}: {e}') from None
    return r


def bag_info(path: Union[str, os.PathLike]) -> dict:
    """Summary of a bag, like ``ros2 bag info``.

    Counts, start, end and duration come from scanning the messages, so they
    are right for a bag cut short by a crash too.

    Returns
    -------
    dict
        ``path``, ``version``, ``storage``, ``ros_distro``, ``files``,
        ``complete`` (False: provisional metadata, the recorder did not
        close), ``message_count``, ``start_s``, ``end_s``, ``duration_s``,
        and ``topics``: list of ``{name, type, count, serialization_format,
        qos}``.
    """
    import yaml

    path = Path(path)
    r = _reader(path)
    try:
        counts = {c.topic: 0 for c in r.connections}
        t_min, t_max = None, None
        for conn, ts, _ in r.messages():
            counts[conn.topic] += 1
            t_min = ts if t_min is None else min(t_min, ts)
            t_max = ts if t_max is None else max(t_max, ts)
        topics = [
            {
                'name': c.topic,
                'type': c.msgtype,
                'count': counts[c.topic],
                'serialization_format': c.ext.serialization_format,
                'qos': [q.reliability.name.lower() for q in c.ext.offered_qos_profiles],
            }
            for c in r.connections
        ]
        custom = r.custom_data if hasattr(r, 'custom_data') else None
    finally:
        r.close()
    meta = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    custom = meta.get('custom_data') or {}
    total = sum(counts.values())
    return {
        'path': str(path),
        'version': meta['version'],
        'storage': meta['storage_identifier'],
        'ros_distro': meta.get('ros_distro'),
        'files': list(meta.get('relative_file_paths', [])),
        'complete': custom.get('soft_gripper.complete', 'true') == 'true',
        'message_count': total,
        'start_s': (t_min or 0) / _NS,
        'end_s': (t_max or 0) / _NS,
        'duration_s': ((t_max - t_min) / _NS) if total else 0.0,
        'topics': topics,
    }


def format_bag_info(info: dict) -> str:
    """``ros2 bag info``-style text of :func:`bag_info`'s result."""
    size = sum(
        (Path(info['path']) / f).stat().st_size
        for f in info['files']
        if (Path(info['path']) / f).exists()
    )
    lines = [
        f"Files:             {', '.join(info['files'])}",
        f"Bag size:          {size / 1024:.1f} KiB",
        f"Storage id:        {info['storage']}",
        f"ROS distro:        {info['ros_distro']}",
        f"Metadata version:  {info['version']}"
        + ('' if info['complete'] else '  (provisional: the recorder did not close the bag)'),
        f"Duration:          {info['duration_s']:.9f}s",
        f"Start:             {info['start_s']:.9f}",
        f"End:               {info['end_s']:.9f}",
        f"Messages:          {info['message_count']}",
    ]
    width = max((len(t['name']) for t in info['topics']), default=0)
    for i, t in enumerate(info['topics']):
        head = 'Topic information: ' if i == 0 else ' ' * 19
        lines.append(
            f"{head}Topic: {t['name']:<{width}} | Type: {t['type']} | "
            f"Count: {t['count']} | Serialization Format: "
            f"{t['serialization_format']}"
        )
    if not info['topics']:
        lines.append('Topic information: (none)')
    return '\n'.join(lines)


def read_messages(
    path: Union[str, os.PathLike], topics: Optional[Iterable[str]] = None
) -> Iterator[Tuple[str, int, object]]:
    """Yield ``(topic, timestamp_ns, message)`` in bag order, deserialized by the typestore."""
    ts = typestore()
    r = _reader(path)
    try:
        want = None if topics is None else set(topics)
        conns = [c for c in r.connections if want is None or c.topic in want]
        if not conns:
            return
        for conn, t_ns, raw in r.messages(connections=conns):
            yield conn.topic, t_ns, ts.deserialize_cdr(raw, conn.msgtype)
    finally:
        r.close()


@dataclass
class TopicSeries:
    """One topic as arrays.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Header stamp in seconds for stamped messages (``/clock``: the clock
        value), else the bag (receive) timestamp.
    t_bag : ndarray, shape (n,)
        Bag timestamp, s.
    values : ndarray, shape (n, k)
        Per topic type: JointState → ``[pos1, pos2, vel1, vel2, eff1,
        eff2]`` (joints in :data:`JOINT_NAMES` order when named);
        Float64MultiArray → ``data``; PoseStamped → ``[x, y, theta]``;
        WrenchStamped → ``[fx, fy, tz]``; Clock → ``[clock]``.
    columns : tuple of str
    """

    t: np.ndarray
    t_bag: np.ndarray
    values: np.ndarray
    columns: tuple

    def __len__(self) -> int:
        return len(self.t)

    def col(self, name: str) -> np.ndarray:
        return self.values[:, self.columns.index(name)]


@dataclass
class BagData:
    """Every topic of a bag as :class:`TopicSeries`, keyed by topic name."""

    path: str
    topics: Dict[str, TopicSeries] = field(default_factory=dict)

    def get(self, topic: str) -> Optional[TopicSeries]:
        s = self.topics.get(topic)
        return s if s is not None and len(s) else None


def _stamp(h) -> float:
    return h.stamp.sec + h.stamp.nanosec * 1e-9


def _yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _joint_row(msg, names=JOINT_NAMES) -> list:
    idx = [list(msg.name).index(n) if n in msg.name else i for i, n in enumerate(names)]
    row = []
    for fld in ('position', 'velocity', 'effort'):
        a = np.asarray(getattr(msg, fld), float)
        row += [float(a[i]) if i < len(a) else math.nan for i in idx]
    return row


def _convert(msgtype: str, msg) -> Tuple[Optional[float], list, tuple]:
    """(stamp or None, row, columns) of one message."""
    if msgtype == 'sensor_msgs/msg/JointState':
        return (
            _stamp(msg.header),
            _joint_row(msg),
            (
                'position_right',
                'position_left',
                'velocity_right',
                'velocity_left',
                'effort_right',
                'effort_left',
            ),
        )
    if msgtype == 'geometry_msgs/msg/PoseStamped':
        p = msg.pose
        return (
            _stamp(msg.header),
            [p.position.x, p.position.y, _yaw(p.orientation)],
            ('x', 'y', 'theta'),
        )
    if msgtype == 'geometry_msgs/msg/WrenchStamped':
        w = msg.wrench
        return _stamp(msg.header), [w.force.x, w.force.y, w.torque.z], ('fx', 'fy', 'tz')
    if msgtype == 'rosgraph_msgs/msg/Clock':
        s = msg.clock.sec + msg.clock.nanosec * 1e-9
        return s, [s], ('clock',)
    if msgtype == 'std_msgs/msg/Float64MultiArray':
        d = [float(v) for v in msg.data]
        return None, d, tuple(f'data{i}' for i in range(len(d)))
    raise KeyError(msgtype)


def extract(path: Union[str, os.PathLike], topics: Optional[Iterable[str]] = None) -> BagData:
    """Read a bag's contract topics into numpy arrays (see :class:`TopicSeries`).

    Topics of other types are skipped. A Float64MultiArray topic whose
    messages change length is truncated to the shortest.
    """
    ts = typestore()
    r = _reader(path)
    rows: Dict[str, list] = {}
    info: Dict[str, tuple] = {}
    try:
        want = None if topics is None else set(topics)
        conns = [c for c in r.connections if want is None or c.topic in want]
        for conn, t_ns, raw in r.messages(connections=conns) if conns else ():
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            try:
                stamp, row, cols = _convert(conn.msgtype, msg)
            except KeyError:
                continue
            rows.setdefault(conn.topic, []).append(
                (t_ns * 1e-9 if stamp is None else stamp, t_ns * 1e-9, row)
            )
            info[conn.topic] = cols
        all_topics = [c.topic for c in conns]
    finally:
        r.close()
    data = BagData(str(path))
    for topic in all_topics:
        rr = rows.get(topic, [])
        cols = info.get(topic, ())
        if rr:
            k = min(len(x[2]) for x in rr)
            vals = np.array([x[2][:k] for x in rr], float).reshape(len(rr), k)
            cols = cols[:k]
        else:
            vals = np.zeros((0, len(cols)))
        data.topics[topic] = TopicSeries(
            np.array([x[0] for x in rr], float), np.array([x[1] for x in rr], float), vals, cols
        )
    return data
