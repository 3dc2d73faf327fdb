"""``bag_recorder``: record topics to a rosbag2 bag (MCAP, metadata v9) without rosbag2.

For a pip install, where ``ros2 bag record`` is absent. The bag is an
ordinary rosbag2 bag written with the ``rosbags`` library (see
:mod:`soft_gripper.io.bags`): ``ros2 bag info/play``, Foxglove and
``rosbags`` read it, and ``soft-gripper plot`` / ``bag-info`` read bags of
``ros2 bag record`` as well.

Usage::

    bag_recorder --ros-args -p output:=run1                   # the contract topics
    bag_recorder --ros-args -p output:=run1 -p use_sim_time:=true
    bag_recorder --ros-args -p output:=run1 -p topics:="['/joint_states', '/chatter:std_msgs/msg/String']"

Parameters
----------
output : str (required)
    Bag directory to create.
topics : string array
    Topics to record; default the topic contract (``/joint_states``,
    ``/pid_controller/reference``, ``/effort_controller/commands``,
    ``/object_pose/predicted``, ``/object_pose/simulated``, both fingertip
    wrenches, ``/clock``) and ``/pid_controller/controller_state``. The type
    of those is known, so each is
    subscribed at once; any other topic is subscribed when a publisher
    appears (its type is discovered), or at once if given as
    ``topic:pkg/msg/Type``.
overwrite : bool, default false
    Replace an existing bag at ``output``. Without it an existing
    ``output`` is refused: the node logs why and exits with status 1 before
    subscribing to anything.
discovery_timeout_s : float, default 5.0
    At start the node polls the graph quickly (every 0.1 s) for at most this
    long, waiting for the publishers of the topics, then logs which topics
    have none yet and keeps polling every ``discovery_period_s``: topics
    that appear later are picked up.
discovery_period_s : float, default 1.0
flush_period_s : float, default 0.5
    Wall-clock period at which the pending MCAP chunk and a provisional
    ``metadata.yaml`` are written: a recorder killed by SIGKILL leaves a bag
    readable up to its last flush (at most this long before the kill).
chunk_bytes : int, default 262144
    A chunk is also flushed as soon as it holds this many bytes.
depth : int, default 10000
    Subscription queue depth: 10 s of a 1 kHz topic, so that a recorder
    starved for a while on a busy host catches up instead of losing messages.

Behaviour
---------
* Messages are received serialized (``raw=True``) and written unchanged: no
  deserialization, no re-encoding.
* The subscription QoS matches the publishers: best effort if any
  publisher of the topic (or the contract, for ``/clock``) is best effort,
  else reliable; transient local only if every publisher is (so that the
  latched reference of ``grasp_sequencer`` is recorded even when it was
  published before the recorder started; a contract topic, subscribed at
  once as volatile, is re-subscribed when its publishers are discovered,
  skipping the latched sample if it was recorded already). The
  publishers' offered QoS profiles are stored in the bag, as rosbag2 does.
* Each message's bag timestamp is its receive time on the node's clock:
  wall time by default, simulated time (``/clock``) as soon as a synchronous
  simulator publishes it or with ``use_sim_time:=true`` — which is how the demo records, so that the bag
  time axis is simulated time. Before the first ``/clock`` message
  simulated time is 0. A timestamp that would go backwards (the simulation
  was reset) is clamped to the previous one, see
  :class:`~soft_gripper.io.bags.BagWriter`.
* The node spins rclpy's ``EventsExecutor`` (``rclpy.experimental``, C++),
  which keeps up with the demo's ~3-4 k messages/s on two cores where the
  ``SingleThreadedExecutor`` loses messages above ~1.5 k/s; the environment
  variable ``SOFT_GRIPPER_EXECUTOR=single`` selects the latter (as for every
  node, :func:`~soft_gripper.nodes.node_support.make_executor`). It keeps up
  with the simulator in its default synchronous pacing at real-time factor 1
  (~3 k messages/s); an uncapped ``lockstep`` loop can outrun it on a small
  machine (messages beyond ``depth`` per topic are then lost): record at a
  real-time factor the recorder sustains.
* SIGINT (Ctrl-C) or SIGTERM closes the bag cleanly (MCAP summary and final
  ``metadata.yaml``); the node logs the message counts and exits 0. Before
  closing it writes what its subscriptions have already received — a recorder
  that fell behind on a busy host holds up to ``depth`` messages per topic —
  until no message arrives for 0.2 s (at most 5 s): a Ctrl-C right after the
  publishers stop loses none of what they published.
"""

from __future__ import annotations

import importlib
import signal
import sys
import time
from typing import Dict, List, Optional, Tuple

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..io import bags
from .node_support import follow_sim_clock, init_with_stop_signals, make_executor

__all__ = ['BagRecorder', 'main', 'rosbags_qos', 'message_class']


def message_class(msgtype: str):
    """The Python class of ``pkg/msg/Type`` (imported from ``pkg.msg``).

    Raises
    ------
    ValueError
        Malformed name, or the package or type is not installed.
    """
    parts = msgtype.split('/')
    if len(parts) != 3 or parts[1] != 'msg':
        raise ValueError(f'message type {msgtype!r} is not of the form pkg/msg/Type')
    try:
        return getattr(importlib.import_module(f'{parts[0]}.msg'), parts[2])
    except (ImportError, AttributeError) as e:
        raise ValueError(f'message type {msgtype!r} is not installed: {e}') from None


def _qos_time(duration) -> Tuple[int, int]:
    ns = int(getattr(duration, 'nanoseconds', 0))
    if ns >= 2147483647 * 1_000_000_000 or ns < 0:
        return 2147483647, 4294967295  # rmw's "infinite", as rosbag2 writes it
    return ns // 1_000_000_000, ns % 1_000_000_000


def rosbags_qos(profile: QoSProfile):
    """An rclpy :class:`QoSProfile` as a rosbags ``Qos`` (for ``offered_qos_profiles``)."""

    def name(policy):
        return getattr(policy, 'name', None)

    return bags.rosbags_qos_of(
        name(profile.reliability),
        profile.depth,
        name(profile.durability),
        history=name(profile.history),
        liveliness=name(profile.liveliness),
        deadline=_qos_time(profile.deadline),
        lifespan=_qos_time(profile.lifespan),
        liveliness_lease=_qos_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions,
    )


#: The recorder's default topics: the contract and the PID's controller state, which
#: docs/interfaces.md's ``ros2 bag record`` line records too (a live run's extra; the
#: offline bags of :func:`soft_gripper.io.bags.record_offline` hold the contract only).
CONTROLLER_STATE_TOPIC = '/pid_controller/controller_state'
RECORDED_TOPICS: Dict[str, str] = {
    **bags.CONTRACT_TOPICS,
    CONTROLLER_STATE_TOPIC: 'std_msgs/msg/Float64MultiArray',
}


def _parse_topic(entry: str) -> Tuple[str, Optional[str]]:
    """``'/t'`` or ``'/t:pkg/msg/T'`` → (topic, type or None); contract types filled in."""
    entry = entry.strip()
    topic, _, msgtype = entry.partition(':')
    if not topic.startswith('/'):
        topic = '/' + topic
    return topic, (msgtype or RECORDED_TOPICS.get(topic))


#: what rmw reports as a publisher's node name before that node's graph entry arrives
_UNKNOWN_NODE_NAME = '_NODE_NAME_UNKNOWN_'


def publisher_names(infos) -> str:
    """The publishers' node names for the log (``'/ns/name'`` outside the root namespace).

    Parameters
    ----------
    infos : sequence of rclpy.topic_endpoint_info.TopicEndpointInfo
        The publishers of one topic.

    Returns
    -------
    str
        The distinct names, sorted and comma-separated; the graph learns a publisher's
        node name after the publisher itself, so names not known yet are left out, and
        ``'node name not discovered yet'`` stands for none known.
    """
    names = sorted(
        {
            (
                i.node_name
                if i.node_namespace in ('', '/')
                else f"{i.node_namespace.rstrip('/')}/{i.node_name}"
            )
            for i in infos
            if i.node_name != _UNKNOWN_NODE_NAME
        }
    )
    return ', '.join(names) or 'node name not discovered yet'


class BagRecorder(Node):
    """Subscribe raw to the configured topics and write them to a :class:`BagWriter`.

    Raises
    ------
    soft_gripper.io.bags.BagError
        From the constructor: ``output`` is empty, or exists and
        ``overwrite`` is false.
    """

    def __init__(self, **kwargs) -> None:
        super().__init__('bag_recorder', **kwargs)
        self.declare_parameter('output', '')
        self.declare_parameter('topics', list(RECORDED_TOPICS))
        self.declare_parameter('overwrite', False)
        self.declare_parameter('discovery_timeout_s', 5.0)
        self.declare_parameter('discovery_period_s', 1.0)
        self.declare_parameter('flush_period_s', 0.5)
        self.declare_parameter('chunk_bytes', bags.DEFAULT_CHUNK_BYTES)
        self.declare_parameter('depth', 10000)
        gp = lambda n: self.get_parameter(n).value  # noqa: E731
        output = str(gp('output'))
        if not output:
            raise bags.BagError(
                'parameter output is empty: give the bag directory, e.g. --ros-args -p output:=run1'
            )
        self.discovery_timeout_s = float(gp('discovery_timeout_s'))
        self.discovery_period_s = float(gp('discovery_period_s'))
        self.flush_period_s = float(gp('flush_period_s'))
        self.depth = int(gp('depth'))
        self.wanted: Dict[str, Optional[str]] = {}
        for entry in gp('topics'):
            topic, msgtype = _parse_topic(str(entry))
            self.wanted[topic] = msgtype
        self._subs: Dict[str, object] = {}
        self._sub_qos: Dict[str, Tuple[bool, bool]] = {}  # (best effort, transient local)
        self._last_payload: Dict[str, bytes] = {}
        self._skip_once: Dict[str, Optional[bytes]] = {}
        self._types: Dict[str, str] = {}
        self._announced: set = set()
        self._t_start = time.monotonic()
        self._reported_missing = False
        # last: nothing between opening the bag and returning can fail
        self.writer = bags.BagWriter(
            output,
            overwrite=bool(gp('overwrite')),
            chunk_bytes=int(gp('chunk_bytes')),
            custom_data={'soft_gripper.source': 'bag_recorder'},
        ).open()

    def start(self) -> None:
        """Subscribe to the topics of known type and poll the graph once."""
        self._t_start = time.monotonic()
        for topic, msgtype in list(self.wanted.items()):
            if msgtype is not None:
                self._subscribe(topic, msgtype, topic in bags.BEST_EFFORT_TOPICS, False)
        self.discover()
        self.get_logger().info(
            f'recording {len(self.wanted)} topic(s) to '
            f'{self.writer.path} (mcap, rosbag2 metadata v9)'
        )

    # -- discovery ---------------------------------------------------------------

    def _publisher_info(self, topic: str):
        try:
            return self.get_publishers_info_by_topic(topic)
        except Exception:  # graph queries fail transiently while shutting down
            return []

    def discover(self) -> List[str]:
        """Poll the graph once: subscribe to new topics, record offered QoS, adapt QoS.

        Returns
        -------
        list of str
            Topics still without a publisher.
        """
        missing = []
        for topic, msgtype in self.wanted.items():
            infos = [i for i in self._publisher_info(topic) if i.node_name != self.get_name()]
            if not infos:
                missing.append(topic)
                continue
            types = sorted({i.topic_type for i in infos})
            chosen = msgtype or types[0]
            if chosen not in types:
                self.get_logger().warn(
                    f'{topic}: publishers offer {types}, not {chosen}; recording {chosen} only',
                    once=True,
                )
            if len(types) > 1 and msgtype is None:
                self.get_logger().warn(
                    f'{topic}: several types {types}; recording {chosen}', once=True
                )
            mine = [i for i in infos if i.topic_type == chosen]
            if not mine:
                continue
            best_effort = topic in bags.BEST_EFFORT_TOPICS or any(
                i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in mine
            )
            transient = all(
                i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in mine
            )
            if topic not in self._subs:
                self._subscribe(topic, chosen, best_effort, transient)
                if topic not in self._subs:  # type not installed: logged once
                    continue
            elif self._sub_qos[topic] != (best_effort, transient):
                self.get_logger().info(
                    f'{topic}: publishers are {"best effort" if best_effort else "reliable"}, '
                    f'{"transient local" if transient else "volatile"}; re-subscribing so'
                )
                self.destroy_subscription(self._subs.pop(topic))
                if transient:
                    # the latched sample may be one already recorded: skip that duplicate
                    self._skip_once[topic] = self._last_payload.get(topic)
                self._subscribe(topic, chosen, best_effort, transient)
            if not self.writer.has_topic(topic):
                self._add_to_bag(topic, [rosbags_qos(i.qos_profile) for i in mine])
            if topic not in self._announced:
                self._announced.add(topic)
                self.get_logger().info(
                    f'{topic}: {len(mine)} publisher(s) found ({publisher_names(mine)})'
                )
        now = time.monotonic()
        if (
            missing
            and not self._reported_missing
            and now - self._t_start >= self.discovery_timeout_s
        ):
            self._reported_missing = True
            self.get_logger().warn(
                f'no publisher yet on {missing} after {self.discovery_timeout_s:.1f} s; '
                f'recording the others and still watching for these'
            )
        return missing

    def _subscribe(self, topic: str, msgtype: str, best_effort: bool, transient: bool) -> None:
        try:
            cls = message_class(msgtype)
        except ValueError as e:
            self.get_logger().error(f'{topic}: {e}; not recording it', once=True)
            self.wanted[topic] = msgtype
            return
        self._types[topic] = msgtype
        self.wanted[topic] = msgtype
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=self.depth,
            reliability=ReliabilityPolicy.BEST_EFFORT
            if best_effort
            else ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE,
        )
        self._subs[topic] = self.create_subscription(
            cls, topic, lambda data, t=topic: self._on_message(t, data), qos, raw=True
        )
        self._sub_qos[topic] = (best_effort, transient)
        self.get_logger().info(
            f'subscribed to {topic} [{msgtype}] '
            f'({"best effort" if best_effort else "reliable"}'
            f'{", transient local" if transient else ""})'
        )

    def _add_to_bag(self, topic: str, offered: list) -> None:
        msgtype = self._types[topic]
        try:
            self.writer.add_topic(topic, msgtype, offered)
        except bags.BagError:
            msgdef, rihs = _definition_from_share(msgtype)
            if msgdef is None:
                raise
            self.writer.add_topic(topic, msgtype, offered, msgdef=msgdef, rihs01=rihs)

    # -- messages ----------------------------------------------------------------

    def _on_message(self, topic: str, data: bytes) -> None:
        if topic in self._skip_once:
            dup = self._skip_once.pop(topic)
            if dup is not None and data == dup:
                return
        self._last_payload[topic] = data
        if not self.writer.has_topic(topic):
            infos = [i for i in self._publisher_info(topic) if i.topic_type == self._types[topic]]
            self._add_to_bag(
                topic, [rosbags_qos(i.qos_profile) for i in infos] or [bags.default_qos(topic)]
            )
        self.writer.write(topic, self.get_clock().now().nanoseconds, data)

    def flush(self) -> None:
        self.writer.flush()

    def close(self) -> Dict[str, int]:
        """Close the bag; returns the counts per topic."""
        counts = self.writer.counts()
        self.writer.close()
        return counts


def _definition_from_share(msgtype: str):
    """(msgdef, rihs01) of a type absent from the Jazzy typestore, from its installed .msg."""
    import os
    from pathlib import Path

    from rosbags.typesys import get_types_from_msg

    pkg, _, name = msgtype.split('/')
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    for prefix in prefixes:
        f = Path(prefix) / 'share' / pkg / 'msg' / f'{name}.msg'
        if f.is_file():
            ts = bags.typestore()
            ts.register(get_types_from_msg(f.read_text(), msgtype))
            msgdef, _ = ts.generate_msgdef(msgtype, ros_version=2)
            return msgdef, ts.hash_rihs01(msgtype)
    return None, None


#: After Ctrl-C: drain the subscriptions until they are quiet this long, at most DRAIN_LIMIT_S
#: (0.5 s: a margin for a loaded host, at the cost of half a second at exit; what the
#: transport lost while the recorder was stalled comes back only at the reliable writer's
#: next heartbeat, 3 s by default with Fast DDS, which no drain waits for)
DRAIN_QUIET_S = 0.5
DRAIN_LIMIT_S = 5.0


def _drain(node: 'BagRecorder', executor) -> None:
    """Write the messages already received but not yet taken (bounded)."""
    end = time.monotonic() + DRAIN_LIMIT_S
    quiet_since = time.monotonic()
    seen = sum(node.writer.counts().values())
    while rclpy.ok() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)
        now_seen = sum(node.writer.counts().values())
        if now_seen != seen:
            seen, quiet_since = now_seen, time.monotonic()
        elif time.monotonic() - quiet_since >= DRAIN_QUIET_S:
            return


def main(args=None) -> int:
    """Console script ``bag_recorder``."""
    # Ctrl-C / SIGTERM end the spin loop, not the context: the messages still queued in
    # the subscriptions are drained into the bag before it closes
    stop, _ = init_with_stop_signals(args)
    try:
        node = BagRecorder()
    except bags.BagError as e:
        rclpy.logging.get_logger('bag_recorder').error(str(e))
        rclpy.try_shutdown()
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        rclpy.try_shutdown()
        return 0
    executor = make_executor()
    follow_sim_clock(node)  # a synchronous simulator's /clock, unless set by hand
    executor.add_node(node)
    # not the node's logger: after Ctrl-C the context (and /rosout) is gone
    log = rclpy.logging.get_logger('soft_gripper.bag_recorder')
    next_discovery = time.monotonic()
    next_flush = time.monotonic() + node.flush_period_s
    try:
        node.start()
        while rclpy.ok() and not stop.is_set():
            executor.spin_once(timeout_sec=0.05)
            now = time.monotonic()
            if now >= next_discovery:
                node.discover()
                fast = now - node._t_start < node.discovery_timeout_s
                next_discovery = now + (0.1 if fast else node.discovery_period_s)
            if now >= next_flush:
                node.flush()
                next_flush = now + node.flush_period_s
        _drain(node, executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        # a second Ctrl-C must not interrupt writing the summary
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
        counts = node.close()
        log.info(
            f'bag {node.writer.path} closed: ' + ', '.join(f'{t} {n}' for t, n in counts.items())
            if counts
            else f'bag {node.writer.path} closed: no messages'
        )
        try:
            node.destroy_node()
        except Exception:
            pass
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
