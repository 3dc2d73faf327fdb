"""Small helpers shared by the node executables (rclpy only, no numerics).

* :func:`run` — the body of every ``main()``: init, spin, clean shutdown on
  Ctrl-C / external shutdown, exit code.
* :class:`ParamSpec` and :func:`declare` — parameters declared with a
  descriptor (description, range, read-only flag), so that ``ros2 param
  describe`` shows the unit and range and rclpy itself refuses an
  out-of-range value.
* :class:`Throttle` — at most one log line per key per period, counting the
  suppressed ones, so that a flood of bad messages costs one line a second
  and still says how many were dropped.
* :func:`steady_clock` — timers that keep running when simulated time stops
  (watchdogs must not depend on ``/clock``).
* :func:`follow_sim_clock` — a node follows ``/clock`` as soon as a simulator
  publishes it, unless the user set ``use_sim_time`` explicitly.
* :func:`hidden_node` — a process's helper node that the command line's
  ``__node:=`` (a launch file's ``name=``) does not rename.
* :func:`make_executor` — rclpy's C++ ``EventsExecutor`` (measured faster than
  the ``SingleThreadedExecutor``, docs/performance.md), with a fallback.
"""

from __future__ import annotations

import re
import signal
import sys
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Dict, Optional, Sequence

import numpy as np
import rclpy
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

__all__ = [
    'ParamSpec',
    'declare',
    'param_values',
    'check_specs',
    'Throttle',
    'steady_clock',
    'follow_sim_clock',
    'switch_to_sim_clock',
    'make_executor',
    'jitter_us',
    'private_node',
    'close_private_node',
    'run',
    'refuse',
    'accept',
    'SetParametersResult',
    'hidden_node',
    'topic_remaps',
]

_NUMBERS = re.compile(r'[-+]?(?:\d+\.?\d*(?:e[-+]?\d+)?)', re.IGNORECASE)

#: Joint names of the contract (docs/interfaces.md), right finger first.
DEFAULT_JOINT_NAMES = ['right_finger_joint', 'left_finger_joint']


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, default, description and (optional) range."""

    name: str
    default: Any
    description: str
    lo: Optional[float] = None
    hi: Optional[float] = None
    read_only: bool = False
    additional: str = ''


def declare(node: Node, specs: Sequence[ParamSpec]) -> Dict[str, Any]:
    """Declare ``specs`` on ``node`` and return ``{name: value}``.

    A numeric spec with ``lo``/``hi`` gets a floating-point or integer range
    in its descriptor (rclpy refuses values outside it, at start-up and at
    run time, with a reason naming the range). A floating-point spec is
    declared as a double (static type) and stays one: an integer, as users
    type it (``ros2 param set /pid_controller gains.right_finger_joint.p 300``
    or ``p: 300`` in a parameter file), is stored as the double it stands for
    (:func:`_integers_as_doubles`, before rclpy looks at the type). Not with
    ``dynamic_typing``: rclpy then writes a set's type into the stored
    descriptor before any check, so even a refused ``p true`` would leave the
    parameter a boolean.

    Raises
    ------
    ValueError
        A start-up value is refused by :func:`check_specs` (named).
    """
    floats = _integers_as_doubles(node)
    out = {}
    for s in specs:
        d = ParameterDescriptor(
            description=s.description, read_only=s.read_only, additional_constraints=s.additional
        )
        if s.lo is not None and s.hi is not None:
            if isinstance(s.default, bool):
                pass
            elif isinstance(s.default, int):
                d.integer_range = [IntegerRange(from_value=int(s.lo), to_value=int(s.hi), step=0)]
            elif isinstance(s.default, float):
                d.floating_point_range = [
                    FloatingPointRange(from_value=float(s.lo), to_value=float(s.hi), step=0.0)
                ]
        if _is_float(s):
            floats.add(s.name)
            out[s.name] = _declare_double(node, s, d)
        else:
            out[s.name] = node.declare_parameter(s.name, s.default, d).value
    values, reason = check_specs(specs, out)
    if reason:
        raise ValueError(reason)
    return values


def _declare_double(node: Node, s: ParamSpec, d: ParameterDescriptor) -> float:
    """Declare a double whose start-up value (override or default) may be an integer.

    rclpy takes an override of another type only with dynamic typing: read the
    override that way, then declare again as a static double with its value.
    """
    probe = ParameterDescriptor(dynamic_typing=True)
    value = node.declare_parameter(s.name, s.default, probe).value
    node.undeclare_parameter(s.name)
    if isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, float):
        raise ValueError(f'{s.name} = {value!r}: must be a number ({s.description})')
    return node.declare_parameter(s.name, value, d, ignore_override=True).value


def _integers_as_doubles(node: Node) -> set:
    """The names of ``node``'s double parameters; an integer set on one becomes a double.

    Installed once per node as rclpy's pre-set callback, which runs before the
    type and range checks of every set (the ``SetParameters`` services, as
    ``ros2 param set`` and ``ros2 param load`` call them).
    """
    names = getattr(node, '_sg_double_parameters', None)
    if names is None:
        names = set()
        node._sg_double_parameters = names

        def convert(params):
            return [
                Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
                if p.name in names and p.type_ == Parameter.Type.INTEGER
                else p
                for p in params
            ]

        node.add_pre_set_parameters_callback(convert)
    return names


def _is_float(spec: ParamSpec) -> bool:
    return isinstance(spec.default, float)


def check_specs(specs: Sequence[ParamSpec], values: Dict[str, Any]):
    """Convert integers given for floating-point parameters and check their ranges.

    Returns
    -------
    values : dict
        A copy of ``values`` with every floating-point parameter a float.
    reason : str or None
        Why a value is refused (naming the parameter, the value and the
        range), or None.
    """
    out = dict(values)
    for s in specs:
        if not _is_float(s) or s.name not in out:
            continue
        v = out[s.name]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return out, f'{s.name} = {v!r}: must be a number'
        v = float(v)
        if s.lo is not None and s.hi is not None and not s.lo <= v <= s.hi:
            return out, f'{s.name} = {v!r}: out of range [{s.lo:g}, {s.hi:g}]'
        out[s.name] = v
    return out, None


def param_values(node: Node, names: Sequence[str], updates=()) -> Dict[str, Any]:
    """Current values of ``names`` with the pending ``updates`` (Parameter list) applied."""
    values = {n: node.get_parameter(n).value for n in names}
    for p in updates:
        if p.name in values:
            values[p.name] = p.value
    return values


def refuse(reason: str) -> SetParametersResult:
    """A refused parameter update with its reason."""
    return SetParametersResult(successful=False, reason=reason)


def accept() -> SetParametersResult:
    return SetParametersResult(successful=True)


class Throttle:
    """Rate-limit log lines per key, counting what was suppressed.

    Parameters
    ----------
    period_s : float
        Minimum wall time between two lines with the same key.
    """

    def __init__(self, period_s: float = 1.0) -> None:
        self.period_s = float(period_s)
        self._last: Dict[str, float] = {}
        self._suppressed: Dict[str, int] = {}

    def __call__(self, log: Callable[[str], Any], key: str, text: str) -> bool:
        """Log ``text`` with ``log`` unless ``key`` was logged less than a period ago.

        The key is refined by the *kind* of ``text`` (the text with its
        numbers blanked), so that a flood of one fault costs one line per
        period while a different fault is still logged at once.
        """
        key = key + ':' + _NUMBERS.sub('#', text)
        now = time.monotonic()
        last = self._last.get(key)
        if last is not None and now - last < self.period_s:
            self._suppressed[key] = self._suppressed.get(key, 0) + 1
            return False
        n = self._suppressed.pop(key, 0)
        self._last[key] = now
        line = text + (f' ({n} more like this suppressed)' if n else '')
        # rclpy binds one severity to each line that logs (rcutils_logger.log: "Logger severity
        # cannot be changed between calls"), and the line it sees is this one: each severity is
        # emitted from a line of its own, so one Throttle serves info and warnings alike
        name = getattr(log, '__name__', '')
        if name == 'info':
            log(line)
        elif name in ('warn', 'warning'):
            log(line)
        elif name == 'error':
            log(line)
        elif name == 'debug':
            log(line)
        else:
            log(line)
        return True


def steady_clock() -> Clock:
    """A monotonic clock for watchdog timers (unaffected by ``use_sim_time``)."""
    return Clock(clock_type=ClockType.STEADY_TIME)


def switch_to_sim_clock(node: Node) -> bool:
    """Whether ``node`` runs on simulated time, switching it now if ``/clock`` is published.

    A ``use_sim_time`` the user set (``-p use_sim_time:=...``, a parameter
    file, a launch file) is left alone.
    """
    if node.get_parameter('use_sim_time').value:
        return True
    if 'use_sim_time' in node._parameter_overrides or node.count_publishers('/clock') == 0:
        return False
    node.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])
    node.get_logger().info(
        '/clock is published: following simulated time (use_sim_time set to true)'
    )
    return True


def follow_sim_clock(node: Node, period_s: float = 0.1) -> None:
    """Switch ``node`` to simulated time once ``/clock`` has a publisher.

    A synchronous simulator publishes ``/clock``; every node of the package
    that stamps or schedules by its own clock (sequencer, recorder, object
    frame) then follows it without ``use_sim_time`` being passed by hand.
    Nodes that set ``follows_clock = False`` (the PID and the predictor work
    from the joint states' stamps alone; their watchdogs are steady-clock) are
    left on the wall clock unless the user sets ``use_sim_time``: each
    ``/clock`` subscription would cost their process one more message per
    period. A value
    the user set (``-p use_sim_time:=...``, a parameter file, a launch file)
    is left alone. The switch happens once: a simulator that stops makes the
    clock stand still, it does not jump back to the wall clock.
    """
    if 'use_sim_time' in node._parameter_overrides or node.get_parameter('use_sim_time').value:
        return
    holder = {}

    def check():
        if switch_to_sim_clock(node):
            node.destroy_timer(holder['timer'])

    holder['timer'] = node.create_timer(period_s, check, clock=steady_clock())


def topic_remaps(argv: Optional[Sequence[str]] = None) -> list:
    """The process-wide topic remaps of ``argv``'s ``--ros-args`` (``-r from:=to``).

    Node-name, namespace and node-specific (``node:from:=to``) rules are left
    out: they are the named node's. Returned as ``cli_args`` for a node that
    does not use the global arguments.
    """
    argv = list(sys.argv if argv is None else argv)
    out, in_ros = [], False
    for i, a in enumerate(argv):
        if a == '--ros-args':
            in_ros = True
        elif a == '--':
            in_ros = False
        elif in_ros and a in ('-r', '--remap') and i + 1 < len(argv):
            rule = argv[i + 1]
            source = rule.split(':=', 1)[0]
            if ':=' in rule and not source.startswith('__') and ':' not in source:
                out += ['-r', rule]
    return ['--ros-args', *out] if out else []


def hidden_node(owner: Node, name: str) -> Node:
    """A helper node of ``owner``'s process, hidden (``name`` starts with ``_``) and apart.

    A launch file's ``name=`` reaches the process as the global remap
    ``__node:=<name>``, which renames every node created with the global
    arguments -- a helper node would then share the owner's name (``ros2 node
    list``: "nodes that share an exact name"). This one ignores the global
    arguments (keeping their topic remaps, :func:`topic_remaps`), has no
    parameter services and no rosout publisher: it only carries subscriptions.
    """
    assert name.startswith('_'), f'{name!r}: a hidden node\'s name starts with _'
    return Node(
        name,
        context=owner.context,
        namespace=owner.get_namespace(),
        use_global_arguments=False,
        cli_args=topic_remaps() or None,
        start_parameter_services=False,
        enable_rosout=False,
    )


def jitter_us(intervals, period_s: float) -> Dict[str, float]:
    """Tick jitter of one diagnostics window, µs: ``|interval − period|`` as its median,
    99th percentile and maximum (``jitter_p50_us``, ``jitter_p99_us``, ``jitter_max_us``;
    zero for a window without intervals).

    Parameters
    ----------
    intervals : array_like, shape (n,)
        Wall times between consecutive ticks, s.
    period_s : float
        The loop's period, s.
    """
    iv = np.asarray(intervals, float)
    jit = np.abs(iv - period_s) if iv.size else np.zeros(1)
    return {
        'jitter_p50_us': float(np.percentile(jit, 50) * 1e6),
        'jitter_p99_us': float(np.percentile(jit, 99) * 1e6),
        'jitter_max_us': float(jit.max() * 1e6),
    }


def make_executor(context=None):
    """rclpy's EventsExecutor (C++) where available, else the SingleThreadedExecutor.

    The EventsExecutor is ``rclpy.experimental`` in Jazzy; measured on the
    closed loop it carries about 1.7 times the cycles of the
    SingleThreadedExecutor, whose wait set is rebuilt in Python on every spin
    (docs/performance.md). ``SOFT_GRIPPER_EXECUTOR=single`` selects the
    SingleThreadedExecutor.
    """
    import os

    if os.environ.get('SOFT_GRIPPER_EXECUTOR', 'events') == 'events':
        try:
            from rclpy.experimental import EventsExecutor

            return EventsExecutor(context=context)
        except (ImportError, AttributeError):  # pragma: no cover - older rclpy
            pass
    return SingleThreadedExecutor(context=context)


def private_node(name: str, domain_id: int, executor: Optional[Callable[..., Any]] = None):
    """A node in an rclpy context of its own on ``domain_id``, added to an executor.

    For a process that watches a graph beside its own work (the demo's observer, the tests'
    node): no signal handlers, so Ctrl-C stays the caller's; if the node or the executor
    cannot be made, the context is shut down again before the error propagates.

    Parameters
    ----------
    name : str
        The node's name.
    domain_id : int
        ``ROS_DOMAIN_ID`` of the context.
    executor : callable, optional
        The executor class (called with ``context=``); :func:`make_executor` by default.

    Returns
    -------
    (Context, Node, Executor)
    """
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    context = Context()
    rclpy.init(
        args=[],
        context=context,
        domain_id=domain_id,
        signal_handler_options=SignalHandlerOptions.NO,
    )
    try:
        node = rclpy.create_node(name, context=context)
        spinner = (executor or make_executor)(context=context)
        spinner.add_node(node)
    except Exception:
        context.try_shutdown()
        raise
    return context, node, spinner


def close_private_node(context, node, executor) -> None:
    """Undo :func:`private_node`: stop the executor, destroy the node, and shut the context
    down even if either of those fails."""
    try:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
    finally:
        context.try_shutdown()


def init_with_stop_signals(args: Optional[Sequence[str]] = None):
    """``rclpy.init`` with Ctrl-C / SIGTERM setting an event instead of ending the context.

    rclpy's own handler shuts the context down at once: a callback caught publishing dies
    with a traceback (EventsExecutor logs it as FATAL), destroy_node can no longer send
    anything, and what the subscriptions still hold is lost. Here the first signal sets
    ``stop`` (the spin loop ends between two callbacks); a second raises
    ``KeyboardInterrupt`` (do not wait for a hung callback or a long drain).

    Returns
    -------
    stop : threading.Event
        Set by the first SIGINT or SIGTERM.
    previous : dict
        The handlers replaced, by signal, to restore at exit.
    """
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    previous = {}

    def _on_signal(signum, frame):
        if stop.is_set():
            raise KeyboardInterrupt
        stop.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        previous[sig] = signal.signal(sig, _on_signal)
        # restart interrupted system calls (SA_RESTART) where the kernel allows it; what it
        # does not restart (a serial drain) is handled where it happens (drives.canopen_master)
        signal.siginterrupt(sig, False)
    return stop, previous


def run(*node_factories: Callable[[], Node], args: Optional[Sequence[str]] = None) -> int:
    """Init rclpy, build the node(s), spin until Ctrl-C or ``done``; return an exit code.

    Several factories compose several nodes in one process and one
    executor (in-process composition); every node class of this package
    only wires its interfaces in ``__init__``, so this works for any mix.
    A node may set ``node.done = True`` and ``node.exit_code`` to end the
    spin by itself (the sequencer does when its sequence is over).
    """
    stop, previous = init_with_stop_signals(args)
    nodes = []
    code = 0
    executor = make_executor()
    try:
        for factory in node_factories:
            nodes.append(factory())
            if getattr(nodes[-1], 'follows_clock', True) and not getattr(
                nodes[-1], 'publishes_clock', False
            ):
                follow_sim_clock(nodes[-1])
            executor.add_node(nodes[-1])
        while (
            not stop.is_set() and rclpy.ok() and not any(getattr(n, 'done', False) for n in nodes)
        ):
            executor.spin_once(timeout_sec=0.1)
        code = max([int(getattr(n, 'exit_code', 0)) for n in nodes] or [0])
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    except Exception as exc:
        if nodes and not rclpy.ok():
            # Ctrl-C shut the context down while a callback was publishing: a clean stop
            code = 0
        else:  # a start-up error (bad parameter, bad file) or a bug: say it, exit 1
            print(f'[FATAL] {type(exc).__name__}: {exc}', file=sys.stderr, flush=True)
            code = 1
    finally:
        for node in nodes:
            try:
                executor.remove_node(node)
                node.destroy_node()
            except Exception:  # pragma: no cover - best effort at shutdown
                pass
        executor.shutdown(timeout_sec=1.0)
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return code
