"""Every conversion between ROS messages and numpy arrays, in one place.

The nodes in :mod:`soft_gripper.nodes` are thin: they receive a message,
turn it into arrays with a function from this module, call the ROS-free
core, and turn the result back into a message with another function from
this module. Keeping the conversions here means the topic contract of
``docs/interfaces.md`` (joint order, units, planar pose convention, validation of
incoming commands) is implemented exactly once.

Conventions
-----------
* SI units everywhere (REP-103): m, rad, s, N, N·m.
* A planar pose ``(x, y, theta)`` lives in the x-y plane of its frame;
  ``theta`` is a rotation about +z, stored as the quaternion
  ``(0, 0, sin(theta/2), cos(theta/2))``.
* Every validation failure raises :class:`ValueError` whose message names
  the topic or field and the offending value, so a node can log it as the
  reason for dropping the message.
* A *stamp* argument may be a ``builtin_interfaces/msg/Time``, an
  :class:`rclpy.time.Time`, or a number of seconds (``float`` or ``int``).
"""

from __future__ import annotations

import math
from array import array
from typing import Iterable, Optional, Sequence, Tuple, Union

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Pose, PoseStamped, WrenchStamped
from rclpy.clock import ClockType
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

__all__ = [
    'Stamp',
    'JOINT_STATE_FIELDS',
    'seconds_to_time_msg',
    'seconds_to_time',
    'time_to_seconds',
    'to_time_msg',
    'clock_msg',
    'joint_state_to_arrays',
    'arrays_to_joint_state',
    'float64_array',
    'make_float64_multiarray',
    'pose_stamped',
    'pose_from_msg',
    'wrench_stamped',
    'check_within',
    'CONTROLLER_STATE_FIELDS',
    'controller_state',
    'controller_state_to_arrays',
    'diagnostic_array',
    'diagnostic_values',
]

#: Anything accepted where a message stamp is expected.
Stamp = Union[TimeMsg, Time, float, int]

#: The array fields of ``sensor_msgs/msg/JointState``, in message order.
JOINT_STATE_FIELDS = ('position', 'velocity', 'effort')

_NS_PER_S = 1_000_000_000


# --------------------------------------------------------------------------- time


def seconds_to_time_msg(seconds: float) -> TimeMsg:
    """Convert seconds to a ``builtin_interfaces/msg/Time``.

    Parameters
    ----------
    seconds : float
        Time in seconds; must be finite. Negative values are allowed and
        are floored (``sec`` negative, ``nanosec`` in ``[0, 1e9)``).

    Returns
    -------
    builtin_interfaces.msg.Time
        The stamp, rounded to the nearest nanosecond.

    Raises
    ------
    ValueError
        If ``seconds`` is not finite or does not fit the message's int32
        ``sec`` field.
    """
    msg = TimeMsg()  # (setting fields is cheaper than the keyword constructor)
    set_stamp(msg, seconds)
    return msg


def seconds_to_time(seconds: float, clock_type: ClockType = ClockType.ROS_TIME) -> Time:
    """Convert seconds to an :class:`rclpy.time.Time`.

    Parameters
    ----------
    seconds : float
        Time in seconds; finite and non-negative (rclpy refuses negative
        times).
    clock_type : rclpy.clock.ClockType, optional
        Clock type of the result; ``ROS_TIME`` by default, which is what a
        node's clock uses with or without ``use_sim_time``.

    Returns
    -------
    rclpy.time.Time
        The time, rounded to the nearest nanosecond.

    Raises
    ------
    ValueError
        If ``seconds`` is negative or not finite.
    """
    seconds = float(seconds)
    if not math.isfinite(seconds) or seconds < 0.0:
        raise ValueError(f'time must be finite and >= 0, got {seconds!r} s')
    return Time(nanoseconds=int(round(seconds * _NS_PER_S)), clock_type=clock_type)


def time_to_seconds(stamp: Stamp) -> float:
    """Convert a stamp to seconds as a float.

    Parameters
    ----------
    stamp : builtin_interfaces.msg.Time or rclpy.time.Time or float
        The time to convert. Numbers are returned as floats unchanged.

    Returns
    -------
    float
        Seconds.

    Raises
    ------
    TypeError
        If ``stamp`` is none of the accepted types.
    """
    if isinstance(stamp, TimeMsg):
        return stamp.sec + stamp.nanosec * 1e-9
    if isinstance(stamp, Time):
        return stamp.nanoseconds * 1e-9
    if isinstance(stamp, (int, float, np.floating, np.integer)) and not isinstance(stamp, bool):
        return float(stamp)
    raise TypeError(f'cannot convert {type(stamp).__name__} to seconds')


def to_time_msg(stamp: Stamp) -> TimeMsg:
    """Return ``stamp`` as a ``builtin_interfaces/msg/Time``.

    Parameters
    ----------
    stamp : builtin_interfaces.msg.Time or rclpy.time.Time or float
        A message (returned as is), an rclpy time, or seconds.

    Returns
    -------
    builtin_interfaces.msg.Time

    Raises
    ------
    TypeError
        If ``stamp`` is none of the accepted types.
    ValueError
        If ``stamp`` is a non-finite number of seconds.
    """
    if isinstance(stamp, TimeMsg):
        return stamp
    if isinstance(stamp, Time):
        return stamp.to_msg()
    return seconds_to_time_msg(time_to_seconds(stamp))


def clock_msg(seconds: float) -> Clock:
    """Build a ``rosgraph_msgs/msg/Clock`` for the simulated time ``seconds``.

    Parameters
    ----------
    seconds : float
        Simulated time in seconds.

    Returns
    -------
    rosgraph_msgs.msg.Clock
    """
    msg = Clock()
    msg.clock = seconds_to_time_msg(seconds)
    return msg


# --------------------------------------------------------------------------- helpers


def _finite_list(values: Iterable[float], what: str, expected_len: int) -> list:
    """``values`` as a list of ``expected_len`` finite floats, or raise ValueError naming
    ``what`` (the same checks as :func:`_finite_vector`, without numpy: this runs once per
    message in the 1 kHz loop, where numpy's per-call overhead on 2-vectors dominates)."""
    try:
        out = [float(v) for v in values]
    except (TypeError, ValueError):
        return _finite_vector(values, what, expected_len).tolist()
    if len(out) != expected_len:
        raise ValueError(f'{what}: expected {expected_len} values, got {len(out)}')
    for i, v in enumerate(out):
        if not math.isfinite(v):
            raise ValueError(f'{what}: non-finite value {v!r} at index {i}')
    return out


def _finite_vector(
    values: Iterable[float], what: str, expected_len: Optional[int] = None
) -> np.ndarray:
    """Return ``values`` as a 1-D float64 array, or raise ValueError naming ``what``."""
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{what}: not numeric ({exc})') from None
    if arr.ndim != 1:
        raise ValueError(f'{what}: expected a 1-D array, got shape {arr.shape}')
    if expected_len is not None and arr.shape[0] != expected_len:
        raise ValueError(f'{what}: expected {expected_len} values, got {arr.shape[0]}')
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f'{what}: non-finite value {float(arr[i])!r} at index {i}')
    return arr


def _finite_scalar(value: float, what: str) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f'{what}: non-finite value {value!r}')
    return value


# --------------------------------------------------------------------------- JointState


def joint_state_to_arrays(
    msg: JointState,
    joint_names: Sequence[str],
    *,
    require: Sequence[str] = JOINT_STATE_FIELDS,
) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Extract position, velocity and effort for ``joint_names`` from a JointState.

    Joints are matched by name, so the message may list them in any order
    and may carry extra joints, which are ignored.

    Parameters
    ----------
    msg : sensor_msgs.msg.JointState
        The incoming message.
    joint_names : sequence of str
        The joints wanted, in the order of the returned arrays (the node's
        ``joint_names`` parameter).
    require : sequence of str, optional
        Which of ``'position'``, ``'velocity'``, ``'effort'`` must be
        present (non-empty) in the message. All three by default, as the
        hardware side of the contract publishes all three. A field that is
        not required and is empty in the message is returned filled with
        NaN; a field that is present is always validated.

    Returns
    -------
    position : numpy.ndarray, shape (len(joint_names),)
        Joint angles, rad.
    velocity : numpy.ndarray, shape (len(joint_names),)
        Joint rates, rad/s.
    effort : numpy.ndarray, shape (len(joint_names),)
        Applied torques, N·m.

    Raises
    ------
    ValueError
        If a wanted joint is missing from ``msg.name``, a name is repeated,
        a present field's length differs from ``len(msg.name)``, a required
        field is empty, or a wanted value is not finite. The message names
        the joint and field.
    """
    unknown = set(require) - set(JOINT_STATE_FIELDS)
    if unknown:
        raise ValueError(f'require: unknown JointState field(s) {sorted(unknown)}')
    names = list(msg.name)
    n = len(joint_names)
    if names == list(joint_names):
        # the usual case, once per state in the 1 kHz loop: the joints in order
        out = []
        for field in JOINT_STATE_FIELDS:
            data = getattr(msg, field)
            if len(data) == 0:
                if field in require:
                    raise ValueError(f'/joint_states: field {field!r} is empty')
                out.append(np.full(n, np.nan))
                continue
            if len(data) != n:
                raise ValueError(f'/joint_states: {field!r} has {len(data)} values for {n} names')
            for j, v in zip(joint_names, data):
                if not math.isfinite(v):
                    raise ValueError(
                        f'/joint_states: non-finite {field} {float(v)!r} for joint {j!r}'
                    )
            out.append(np.array(data, dtype=np.float64))
        return out[0], out[1], out[2]
    index = {}
    for i, n in enumerate(names):
        if n in index:
            raise ValueError(f'/joint_states: joint {n!r} appears more than once')
        index[n] = i
    missing = [j for j in joint_names if j not in index]
    if missing:
        raise ValueError(f'/joint_states: missing joint {missing[0]!r} (message has {names})')
    rows = [index[j] for j in joint_names]

    out = []
    for field in JOINT_STATE_FIELDS:
        data = np.asarray(getattr(msg, field), dtype=np.float64)
        if data.size == 0:
            if field in require:
                raise ValueError(f'/joint_states: field {field!r} is empty')
            out.append(np.full(len(rows), np.nan))
            continue
        if data.shape[0] != len(names):
            raise ValueError(
                f'/joint_states: {field!r} has {data.shape[0]} values for {len(names)} names'
            )
        picked = data[rows]
        for j, v in zip(joint_names, picked):
            if not math.isfinite(v):
                raise ValueError(f'/joint_states: non-finite {field} {float(v)!r} for joint {j!r}')
        out.append(picked)
    return out[0], out[1], out[2]


def joint_command_efforts(msg: JointState, joint_names: Sequence[str]) -> np.ndarray:
    """Torques by name from a ``/joint_commands`` message (its ``effort``), N·m.

    Raises
    ------
    ValueError
        As :func:`joint_state_to_arrays`, naming ``/joint_commands``.
    """
    try:
        _, _, u = joint_state_to_arrays(msg, joint_names, require=('effort',))
    except ValueError as exc:
        raise ValueError(str(exc).replace('/joint_states', '/joint_commands')) from None
    return u


def arrays_to_joint_state(
    stamp: Stamp,
    names: Sequence[str],
    position: Sequence[float],
    velocity: Optional[Sequence[float]] = None,
    effort: Optional[Sequence[float]] = None,
) -> JointState:
    """Build a ``sensor_msgs/msg/JointState``.

    Parameters
    ----------
    stamp : builtin_interfaces.msg.Time or rclpy.time.Time or float
        Header stamp (the publishing node's clock).
    names : sequence of str
        Joint names, in the order of the arrays.
    position : array_like, shape (n,)
        Joint angles, rad.
    velocity : array_like, shape (n,), optional
        Joint rates, rad/s; omitted (empty field) if ``None``.
    effort : array_like, shape (n,), optional
        Applied torques, N·m; omitted (empty field) if ``None``.

    Returns
    -------
    sensor_msgs.msg.JointState

    Raises
    ------
    ValueError
        If an array's length differs from ``len(names)`` or holds a
        non-finite value.
    """
    n = len(names)
    msg = JointState()
    msg.header.stamp = to_time_msg(stamp)
    msg.name = [str(s) for s in names]
    # array('d') takes rosidl's fast path (no per-element type checks in the setter)
    msg.position = array('d', _finite_list(position, 'joint_state.position', n))
    if velocity is not None:
        msg.velocity = array('d', _finite_list(velocity, 'joint_state.velocity', n))
    if effort is not None:
        msg.effort = array('d', _finite_list(effort, 'joint_state.effort', n))
    return msg


def set_stamp(stamp_msg: TimeMsg, seconds: float) -> None:
    """Write ``seconds`` into an existing ``builtin_interfaces/msg/Time`` (in place).

    Rounded to the nearest nanosecond; ValueError if not finite or beyond the
    int32 ``sec`` field. The per-period path of the hardware nodes refills the messages it
    publishes instead of constructing new ones (a rosidl constructor costs
    several µs per nested message, at 1 kHz). Same rounding and checks as
    :func:`seconds_to_time_msg`.
    """
    seconds = float(seconds)
    if not math.isfinite(seconds):
        raise ValueError(f'time must be finite, got {seconds!r} s')
    sec, nanosec = divmod(int(round(seconds * _NS_PER_S)), _NS_PER_S)
    if not -(2**31) <= sec < 2**31:
        raise ValueError(f'time {seconds!r} s does not fit builtin_interfaces/Time')
    stamp_msg.sec, stamp_msg.nanosec = sec, nanosec


def refill_joint_state(
    msg: JointState,
    stamp: Stamp,
    position: Sequence[float],
    velocity: Sequence[float],
    effort: Sequence[float],
) -> JointState:
    """Refill a JointState built by :func:`arrays_to_joint_state` (same names) in place.

    Same checks as :func:`arrays_to_joint_state`; returns ``msg``.
    """
    n = len(msg.name)
    if isinstance(stamp, (float, int)) and not isinstance(stamp, bool):
        set_stamp(msg.header.stamp, stamp)
    else:
        msg.header.stamp = to_time_msg(stamp)
    msg.position = array('d', _finite_list(position, 'joint_state.position', n))
    msg.velocity = array('d', _finite_list(velocity, 'joint_state.velocity', n))
    msg.effort = array('d', _finite_list(effort, 'joint_state.effort', n))
    return msg


def refill_clock(msg: Clock, seconds: float) -> Clock:
    """Refill a ``rosgraph_msgs/msg/Clock`` in place (see :func:`set_stamp`)."""
    set_stamp(msg.clock, seconds)
    return msg


# --------------------------------------------------------------------------- Float64MultiArray


def float64_array(msg: Float64MultiArray, expected_len: Optional[int], name: str) -> np.ndarray:
    """Validate a ``std_msgs/msg/Float64MultiArray`` and return its data.

    Parameters
    ----------
    msg : std_msgs.msg.Float64MultiArray
        The incoming message (e.g. on ``/effort_controller/commands`` or
        ``/pid_controller/reference``).
    expected_len : int or None
        Required number of values (the number of joints), or ``None`` to
        accept any length.
    name : str
        Topic name, used in the error message.

    Returns
    -------
    numpy.ndarray, shape (expected_len,)
        A float64 copy of ``msg.data``.

    Raises
    ------
    ValueError
        If the length is wrong or a value is not finite; the message names
        ``name`` and the offending value.
    """
    if expected_len is not None:
        return np.array(_finite_list(msg.data, name, expected_len))
    return _finite_vector(msg.data, name, expected_len).copy()


def make_float64_multiarray(
    values: Sequence[float],
    layout: Optional[Sequence[Tuple[str, int]]] = None,
) -> Float64MultiArray:
    """Build a ``std_msgs/msg/Float64MultiArray``.

    Parameters
    ----------
    values : array_like
        The data; flattened in C order.
    layout : sequence of (str, int), optional
        ``(label, size)`` for each dimension, outermost first, e.g.
        ``[('joint', 2), ('field', 4)]``. Strides are filled in as
        ``std_msgs/MultiArrayLayout`` specifies. By default the layout is
        left empty, as ``forward_command_controller`` expects.

    Returns
    -------
    std_msgs.msg.Float64MultiArray

    Raises
    ------
    ValueError
        If ``layout`` does not multiply out to the number of values.
    """
    data = np.asarray(values, dtype=np.float64).reshape(-1)
    msg = Float64MultiArray()
    msg.data = array('d', data.tobytes())
    if layout:
        sizes = [int(s) for _, s in layout]
        if int(np.prod(sizes)) != data.size:
            raise ValueError(
                f'layout {list(layout)} describes {int(np.prod(sizes))} values, got {data.size}'
            )
        stride = data.size
        for label, size in layout:
            msg.layout.dim.append(
                MultiArrayDimension(label=str(label), size=int(size), stride=int(stride))
            )
            stride //= max(int(size), 1)
    return msg


# --------------------------------------------------------------------------- poses, wrenches


def pose_stamped(stamp: Stamp, frame_id: str, x: float, y: float, theta: float) -> PoseStamped:
    """Build a planar ``geometry_msgs/msg/PoseStamped``.

    Parameters
    ----------
    stamp : builtin_interfaces.msg.Time or rclpy.time.Time or float
        Header stamp.
    frame_id : str
        Frame of the pose (``gripper_base`` in this package).
    x, y : float
        Position in the frame's x-y plane, m.
    theta : float
        Rotation about +z, rad.

    Returns
    -------
    geometry_msgs.msg.PoseStamped
        ``z = 0`` and orientation ``(0, 0, sin(theta/2), cos(theta/2))``.

    Raises
    ------
    ValueError
        If any of ``x``, ``y``, ``theta`` is not finite.
    """
    msg = PoseStamped()
    msg.header.frame_id = str(frame_id)
    return refill_pose_stamped(msg, stamp, x, y, theta)


def refill_pose_stamped(
    msg: PoseStamped, stamp: Stamp, x: float, y: float, theta: float
) -> PoseStamped:
    """Refill a planar PoseStamped in place (same checks as :func:`pose_stamped`)."""
    x = _finite_scalar(x, 'pose.x')
    y = _finite_scalar(y, 'pose.y')
    theta = _finite_scalar(theta, 'pose.theta')
    if isinstance(stamp, (float, int)) and not isinstance(stamp, bool):
        set_stamp(msg.header.stamp, stamp)
    else:
        msg.header.stamp = to_time_msg(stamp)
    msg.pose.position.x = x
    msg.pose.position.y = y
    msg.pose.position.z = 0.0
    msg.pose.orientation.x = 0.0
    msg.pose.orientation.y = 0.0
    msg.pose.orientation.z = math.sin(0.5 * theta)
    msg.pose.orientation.w = math.cos(0.5 * theta)
    return msg


def pose_from_msg(msg: Union[PoseStamped, Pose]) -> Tuple[float, float, float]:
    """Return the planar pose ``(x, y, theta)`` of a Pose or PoseStamped.

    Parameters
    ----------
    msg : geometry_msgs.msg.PoseStamped or geometry_msgs.msg.Pose
        The pose. Its orientation is reduced to the yaw angle (rotation
        about z); ``z`` and any roll/pitch are ignored.

    Returns
    -------
    x, y : float
        Position, m.
    theta : float
        Yaw in ``(-pi, pi]``, rad.

    Raises
    ------
    ValueError
        If a value is not finite or the quaternion is zero.
    """
    pose = msg.pose if isinstance(msg, PoseStamped) else msg
    p, q = pose.position, pose.orientation
    x = _finite_scalar(p.x, 'pose.position.x')
    y = _finite_scalar(p.y, 'pose.position.y')
    qx, qy, qz, qw = (_finite_scalar(v, 'pose.orientation') for v in (q.x, q.y, q.z, q.w))
    if qx * qx + qy * qy + qz * qz + qw * qw == 0.0:
        raise ValueError('pose.orientation: zero quaternion')
    theta = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return x, y, theta


def wrench_stamped(stamp: Stamp, frame: str, fx: float, fy: float, tz: float) -> WrenchStamped:
    """Build a planar ``geometry_msgs/msg/WrenchStamped``.

    Parameters
    ----------
    stamp : builtin_interfaces.msg.Time or rclpy.time.Time or float
        Header stamp.
    frame : str
        Frame the force is expressed in (``gripper_base``).
    fx, fy : float
        In-plane force components, N.
    tz : float
        Torque about +z, N·m.

    Returns
    -------
    geometry_msgs.msg.WrenchStamped
        With ``force.z``, ``torque.x`` and ``torque.y`` zero.

    Raises
    ------
    ValueError
        If a component is not finite.
    """
    msg = WrenchStamped()
    msg.header.stamp = to_time_msg(stamp)
    msg.header.frame_id = str(frame)
    msg.wrench.force.x = _finite_scalar(fx, 'wrench.force.x')
    msg.wrench.force.y = _finite_scalar(fy, 'wrench.force.y')
    msg.wrench.force.z = 0.0
    msg.wrench.torque.x = 0.0
    msg.wrench.torque.y = 0.0
    msg.wrench.torque.z = _finite_scalar(tz, 'wrench.torque.z')
    return msg


# --------------------------------------------------------------------------- limits


def check_within(
    values: Sequence[float],
    lo: Sequence[float],
    hi: Sequence[float],
    what: str,
    names: Optional[Sequence[str]] = None,
    unit: str = '',
) -> np.ndarray:
    """Return ``values`` as an array if ``lo <= values <= hi`` element-wise.

    Raises
    ------
    ValueError
        Naming ``what``, the element (joint name if given), the value and
        the violated limit.
    """
    arr = np.asarray(values, dtype=np.float64)
    for i, v in enumerate(arr):
        label = names[i] if names is not None and i < len(names) else f'index {i}'
        if not lo[i] <= v <= hi[i]:
            raise ValueError(
                f'{what}: {float(v)!r}{unit} for {label} is outside '
                f'[{float(lo[i])!r}, {float(hi[i])!r}]{unit}'
            )
    return arr


# --------------------------------------------------------------------------- controller state

#: Per-joint fields of the controller-state message, in order.
CONTROLLER_STATE_FIELDS = ('reference', 'position', 'velocity', 'error', 'output')


def controller_state(
    joint_names: Sequence[str], reference, position, velocity, error, output
) -> Float64MultiArray:
    """Build the ``/pid_controller/controller_state`` message.

    A ``std_msgs/msg/Float64MultiArray`` of shape (joints, fields): one row
    per joint in ``joint_names`` order, columns
    :data:`CONTROLLER_STATE_FIELDS` (rad, rad, rad/s, rad, N·m). The layout
    labels carry the names: dimension 0 is labelled
    ``joint:<name>,<name>``, dimension 1 ``field:reference,position,...``,
    so a plotting tool can decode it without this package.
    """
    rows = np.column_stack(
        [np.asarray(v, dtype=np.float64) for v in (reference, position, velocity, error, output)]
    )
    return make_float64_multiarray(
        rows,
        layout=[
            ('joint:' + ','.join(joint_names), rows.shape[0]),
            ('field:' + ','.join(CONTROLLER_STATE_FIELDS), rows.shape[1]),
        ],
    )


def controller_state_to_arrays(msg: Float64MultiArray) -> dict:
    """Decode a controller-state message into ``{field: array(joints)}``."""
    dims = msg.layout.dim
    if len(dims) != 2 or not dims[1].label.startswith('field:'):
        raise ValueError('controller_state: layout is not (joint, field)')
    fields = dims[1].label[len('field:') :].split(',')
    data = np.asarray(msg.data, dtype=np.float64).reshape(dims[0].size, dims[1].size)
    out = {f: data[:, i].copy() for i, f in enumerate(fields)}
    out['joint_names'] = dims[0].label[len('joint:') :].split(',')
    return out


# --------------------------------------------------------------------------- diagnostics


def diagnostic_array(
    stamp: Stamp, name: str, hardware_id: str, level: int, message: str, values: dict
):
    """A ``diagnostic_msgs/msg/DiagnosticArray`` with one status.

    ``level`` is 0 (OK), 1 (WARN), 2 (ERROR) or 3 (STALE); ``values`` maps
    keys to anything ``str()`` can show (floats are printed with repr).
    """
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    arr = DiagnosticArray()
    arr.header.stamp = to_time_msg(stamp)
    st = DiagnosticStatus(
        level=bytes([int(level)]),
        name=str(name),
        message=str(message),
        hardware_id=str(hardware_id),
    )
    st.values = [
        KeyValue(key=str(k), value=repr(v) if isinstance(v, float) else str(v))
        for k, v in values.items()
    ]
    arr.status = [st]
    return arr


def diagnostic_values(arr) -> dict:
    """``{key: value-string}`` of the first status of a DiagnosticArray."""
    return {kv.key: kv.value for kv in arr.status[0].values} if arr.status else {}


# --------------------------------------------------------------------------- RViz markers
# in a file of their own (nodes/markers.py, which uses this module); ``m.gripper_markers``
# still works, resolved on first use so that either module can be imported first


def __getattr__(name: str):
    if name == 'gripper_markers':
        from .markers import gripper_markers

        return gripper_markers
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
