"""The hardware side of the topic contract, shared by ``gripper_sim`` and ``dc_motor_driver``.

:class:`HardwareNode` is everything a joint-torque driven plant needs to be
swappable (docs/interfaces.md, "Hardware side"): it publishes
``/joint_states``, receives torques on ``/effort_controller/commands`` (and,
optionally, by name on ``/joint_commands``), validates them, and paces the
plant in one of three modes (docs/interfaces.md, "Pacing"):

``synchronous`` (default)
    Simulated time, as Gazebo's or MuJoCo's ros2_control loops step the
    controller with the plant: publish ``/clock`` and the state, wait for the
    torque command that answers it, advance exactly one period, and publish
    the next state no earlier than ``real_time_factor`` allows on the wall
    clock (1.0: simulated time keeps pace with the wall clock; 0: as fast as
    the loop goes). A slow host lowers the achieved real-time factor
    (reported on ``/diagnostics``); the physics never sees a delay the
    scene did not ask for. ``transport_delay_periods`` = k applies each
    answer k periods late, deterministically, to measure a loop's delay
    margin.

``lockstep``
    ``synchronous`` at ``real_time_factor`` 0 (as fast as possible), kept
    as a name for tests and bag production.

``free_run``
    A steady (wall-clock) timer at ``state_rate_hz``; each tick advances the
    plant by one period with the last valid torque held (zero-order hold),
    whether or not the controller has answered: late answers are a real
    transport delay, as on a real drive bus. For studying a driver's delay
    tolerance, not for runs that must not fault. Ticks more than half a
    period late, or longer than a period, are overruns (counted, reported
    with the real-time factor and jitter percentiles). A torque stream
    stale for ``torque_timeout_s`` makes the plant hold zero torque.

In the synchronous modes an unanswered state is offered again after
``answer_timeout_s`` (``on_answer_timeout: wait``, the default: simulated
time stands still until a controller answers, so a restarted controller
resumes the loop) or the plant advances with zero torque (``zero_torque``);
a refused answer (non-finite, wrong length) makes the plant offer the state
again at once. Never silently skipped.

Torques beyond ``max_abs_torque`` are clamped to it (as ros2_control's
joint-limit enforcement does), with a throttled warning; non-finite or
wrong-length commands are refused and the previous torque is kept.

In every mode the plant holds its initial state (time does not advance)
until the first valid torque command after start-up or ``~/reset``. A plant
that left its model's validity is *faulted*: it stops, publishes its frozen
position with zero velocity and zero effort, says so on ``/diagnostics``, and
waits for ``~/reset``. ``~/reset`` returns the plant to its initial state,
calls the controller's reset service (``controller_reset_service``: its
integral and cached command are cleared) and then waits for a fresh answer.

A subclass provides the plant: :meth:`build_model`, :meth:`model_advance`,
:meth:`model_reset`, :meth:`model_positions`, :meth:`model_velocities`, and
may publish more per step in :meth:`publish_extras`.
"""

from __future__ import annotations

import collections
import time
from typing import Optional, Sequence

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from . import messages as m
from .node_support import (
    DEFAULT_JOINT_NAMES,
    ParamSpec,
    Throttle,
    accept,
    check_specs,
    declare,
    jitter_us,
    param_values,
    refuse,
    steady_clock,
)

PACING_MODES = ('synchronous', 'lockstep', 'free_run')
SYNCHRONOUS_MODES = ('synchronous', 'lockstep')
ON_ANSWER_TIMEOUT = ('wait', 'zero_torque')

# the contract's profiles (nodes/contract.py), under the names the hardware nodes use
from .contract import CLOCK_QOS, COMMAND_QOS, PUBLISH_DEPTH  # noqa: E402,F401
from .contract import STATE_PUBLISH_QOS as JOINT_STATES_QOS  # noqa: E402

#: Longest sleep inside one callback when pacing to the wall clock, s (a
#: real-time factor far below 1 sleeps in pieces of this; services wait as long).
MAX_PACING_SLEEP_S = 0.1
#: Behind the wall-clock schedule by more than this, the schedule restarts from
#: now (a stalled host is not followed by a burst faster than real time), s.
PACING_SLIP_S = 0.02
#: Wall time between two lines about a loop nobody answers (the first at once).
STALL_LOG_PERIOD_S = 10.0
#: How often a state nobody answered yet is offered again before the first
#: command (and a faulted state is re-published), wall s.
OFFER_PERIOD_S = 0.2
#: Wait for the controller's reset service at most this long, wall s.
CONTROLLER_RESET_TIMEOUT_S = 2.0

HARDWARE_SPECS = (
    ParamSpec(
        'joint_names',
        list(DEFAULT_JOINT_NAMES),
        'Joint names, right finger first (docs/interfaces.md)',
        read_only=True,
    ),
    ParamSpec(
        'pacing',
        'synchronous',
        "'synchronous' (simulated time on /clock, one period per answered state, "
        "paced at real_time_factor), 'lockstep' (synchronous, as fast as possible) or "
        "'free_run' (wall-clock timer at state_rate_hz, answers applied when they come)",
        read_only=True,
        additional='one of: synchronous, lockstep, free_run',
    ),
    ParamSpec(
        'real_time_factor',
        1.0,
        'synchronous: target simulated seconds per wall second (0: as fast as the loop allows)',
        0.0,
        1000.0,
    ),
    ParamSpec(
        'transport_delay_periods',
        0,
        'synchronous/lockstep: apply each torque answer this many periods late '
        '(deterministic transport delay, to measure a loop\'s delay margin)',
        0,
        10000,
        read_only=True,
    ),
    ParamSpec(
        'state_rate_hz',
        1000.0,
        'Control/state rate, Hz: one /joint_states per period',
        1.0,
        100000.0,
        read_only=True,
    ),
    ParamSpec(
        'torque_timeout_s',
        0.1,
        'free_run: hold zero torque when no valid command arrived for this long (wall time), s',
        1e-4,
        3600.0,
    ),
    ParamSpec(
        'answer_timeout_s',
        1.0,
        'synchronous/lockstep: report a state left unanswered this long (wall time), s',
        1e-3,
        3600.0,
    ),
    ParamSpec(
        'on_answer_timeout',
        'wait',
        "synchronous/lockstep, after a timeout: 'wait' (offer the state again, time "
        "stands still) or 'zero_torque' (advance one period with zero torque)",
        additional='one of: wait, zero_torque',
    ),
    ParamSpec(
        'max_abs_torque',
        500.0,
        'Torque limit, N·m: larger commands are clamped to it (with a warning)',
        1e-6,
        1e9,
    ),
    ParamSpec(
        'controller_reset_service',
        '/pid_controller/reset',
        "std_srvs/Trigger service called by ~/reset to clear the controller's "
        "integral and cached command ('' for none)",
        read_only=True,
    ),
    ParamSpec(
        'diagnostics_period_s',
        1.0,
        'Period of /diagnostics and of the loop-statistics window (wall), s',
        0.01,
        3600.0,
        read_only=True,
    ),
)


class HardwareNode(Node):
    """Pacing, torque input, watchdogs, reset and diagnostics of a joint-torque plant.

    Parameters
    ----------
    node_name : str
    extra_specs : sequence of ParamSpec
        The subclass's own parameters (declared before :meth:`build_model`).
    **kwargs
        Passed to :class:`rclpy.node.Node` (e.g. ``parameter_overrides``).
    """

    def __init__(self, node_name: str, extra_specs: Sequence[ParamSpec] = (), **kwargs):
        super().__init__(node_name, **kwargs)
        self._specs = tuple(HARDWARE_SPECS) + tuple(extra_specs)
        p = declare(self, self._specs)
        reason = self._check_values(p)
        if reason:
            raise ValueError(reason)
        self.joint_names = list(p['joint_names'])
        self.n = len(self.joint_names)
        self.pacing = p['pacing']
        self.synchronous = self.pacing in SYNCHRONOUS_MODES
        #: run() does not make this node follow /clock: it is the clock
        self.publishes_clock = self.synchronous
        self.period_s = 1.0 / p['state_rate_hz']
        self._cfg = p
        self._delay_k = int(p['transport_delay_periods'])
        self.build_model(p)
        self._log = Throttle(1.0)
        self._stall_log = Throttle(STALL_LOG_PERIOD_S)
        self._stalled_since: Optional[float] = None  # wall time of the first unanswered timeout

        # loop state
        self.t = 0.0
        self.steps = 0
        self.torque = np.zeros(self.n)  # held over the next period
        self._cmd: Optional[np.ndarray] = None  # last valid command
        self._cmd_wall: Optional[float] = None
        self._pipeline: collections.deque = collections.deque(maxlen=self._delay_k + 1)
        self._torque_stale = False
        self._faulted: Optional[str] = None
        self._resetting = False
        self._reset_timer = None
        self._awaiting = False
        self._offered_again = False
        self._sent_wall = 0.0
        self._republished = 0
        self._dups_expected = 0
        self._started = False
        self._said_waiting = False
        self._pace_anchor: Optional[tuple] = None  # (wall, sim t) of the pacing schedule
        self.answer_timeouts = 0
        self.dropped_commands = 0
        self.clamped_commands = 0
        self.overruns = 0
        self._stats_reset(time.monotonic())

        self._js_pub = self.create_publisher(JointState, '/joint_states', JOINT_STATES_QOS)
        # refilled and published every period (no message construction in the loop)
        self._js_msg = m.arrays_to_joint_state(
            0.0, self.joint_names, [0.0] * self.n, [0.0] * self.n, [0.0] * self.n
        )
        self._clock_msg = m.clock_msg(0.0)
        self._clock_pub = (
            self.create_publisher(Clock, '/clock', CLOCK_QOS) if self.synchronous else None
        )
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._cmd_sub = self.create_subscription(
            Float64MultiArray, '/effort_controller/commands', self._on_command, COMMAND_QOS
        )
        self.create_subscription(JointState, '/joint_commands', self._on_joint_command, COMMAND_QOS)
        self.create_service(Trigger, '~/reset', self._on_reset)
        service = p['controller_reset_service']
        self._ctrl_reset = self.create_client(Trigger, service) if service else None
        wall = steady_clock()
        if self.synchronous:
            self.create_timer(0.02, self._on_watch, clock=wall)
        else:
            self.create_timer(self.period_s, self._on_tick, clock=wall)
        self.create_timer(p['diagnostics_period_s'], self._on_diagnostics, clock=wall)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        pace = (
            f"at real-time factor {p['real_time_factor']:g}" if self.pacing == 'synchronous' else ''
        )
        self.get_logger().info(
            f'{self.describe_model()}; pacing {self.pacing} {pace} at '
            f'{1.0 / self.period_s:g} Hz; joints {self.joint_names}'
        )

    # ------------------------------------------------------------ subclass API
    def build_model(self, p: dict) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def describe_model(self) -> str:
        return type(self).__name__

    def model_advance(self, torque: np.ndarray, dt_s: float) -> None:  # pragma: no cover
        raise NotImplementedError

    def model_reset(self) -> None:  # pragma: no cover
        raise NotImplementedError

    def model_positions(self) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def model_velocities(self) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def model_warning(self) -> Optional[str]:
        """A state of the plant worth a WARN on ``/diagnostics`` while it runs on (the
        simulated object released), or None (default)."""
        return None

    def publish_extras(self, stamp, step: int) -> None:
        """Publish more per step (ground truth, markers); nothing by default."""

    def check_model_values(self, values: dict) -> Optional[str]:
        """Validate the subclass's parameters; return a reason to refuse, or None."""
        return None

    def apply_model_values(self, values: dict) -> None:
        """Take accepted run-time parameter values."""

    # ------------------------------------------------------------ parameters
    def _check_values(self, v: dict) -> Optional[str]:
        if v['pacing'] not in PACING_MODES:
            return (
                f"pacing = {v['pacing']!r}: must be one of {', '.join(PACING_MODES)} "
                f"(free_run was called realtime before)"
            )
        if v['on_answer_timeout'] not in ON_ANSWER_TIMEOUT:
            return (
                f"on_answer_timeout = {v['on_answer_timeout']!r}: must be one of "
                f"{', '.join(ON_ANSWER_TIMEOUT)}"
            )
        if v['pacing'] == 'free_run' and v['transport_delay_periods']:
            return (
                f"transport_delay_periods = {v['transport_delay_periods']}: only with "
                f"pacing synchronous or lockstep (free_run's delay is the host's)"
            )
        if len(v['joint_names']) != 2 or len(set(v['joint_names'])) != 2:
            return f"joint_names = {list(v['joint_names'])!r}: need two distinct names"
        return self.check_model_values(v)

    def _on_set_parameters(self, params):
        values, reason = check_specs(
            self._specs, param_values(self, [s.name for s in self._specs], params)
        )
        reason = reason or self._check_values(values)
        if reason:
            self.get_logger().warn(f'parameter update refused: {reason}')
            return refuse(reason)
        if values['real_time_factor'] != self._cfg['real_time_factor']:
            self._pace_anchor = None
        self._cfg = values
        self.apply_model_values(values)
        return accept()

    # ------------------------------------------------------------ input
    def _accept_command(self, u: np.ndarray, source: str) -> None:
        lim = self._cfg['max_abs_torque']
        if np.any(np.abs(u) > lim):
            self.clamped_commands += 1
            self._log(
                self.get_logger().warn,
                'clamp:' + source,
                f'{source}: torque {np.array2string(u, precision=4)} N·m beyond '
                f'max_abs_torque = {lim:g} N·m: clamped',
            )
            u = np.clip(u, -lim, lim)
        if self._resetting:
            return  # an answer to a state before ~/reset
        now = time.monotonic()
        if self._torque_stale:
            self._torque_stale = False
            self.get_logger().info(f'{source}: torque commands resumed')
        if self._stalled_since is not None:
            self.get_logger().info(
                f'{source}: a torque command answered again after '
                f'{now - self._stalled_since:.1f} s without one: the loop runs again'
            )
            self._stalled_since = None
        if (
            self.synchronous
            and self._dups_expected > 0
            and self._cmd is not None
            and np.array_equal(u, self._cmd)
        ):
            # the controller's second answer to a state we offered twice
            self._dups_expected -= 1
            return
        self._cmd, self._cmd_wall = u, now
        if self.synchronous and self._awaiting and not self._faulted:
            self._awaiting = False
            self._dups_expected = self._republished
            self._republished = 0
            self._wait_times.append(now - self._sent_wall)
            self._step(self._delayed(u))
            self._pace()
            self._publish_state()

    def _delayed(self, u: np.ndarray) -> np.ndarray:
        """The torque to apply now: ``u`` from ``transport_delay_periods`` answers ago."""
        if not self._pipeline:
            self._pipeline.extend([u] * (self._delay_k + 1))
        else:
            self._pipeline.append(u)
        return self._pipeline[0]

    def _drop(self, source: str, reason: str) -> None:
        self.dropped_commands += 1
        kept = 'none yet' if self._cmd is None else np.array2string(self._cmd, precision=4)
        again = ''
        if self.synchronous and self._awaiting and not self._offered_again and not self._faulted:
            # offer the state again at once (once per state; later ones wait for the timeout)
            self._offered_again = True
            self._republished += 1
            again = '; offering the state again'
            self._publish_state()
        self._log(
            self.get_logger().warn,
            'drop:' + source,
            f'refused a command on {source}: {reason}; keeping the last valid torques '
            f'({kept} N·m){again}',
        )

    def _on_command(self, msg: Float64MultiArray) -> None:
        try:
            u = m.float64_array(msg, self.n, '/effort_controller/commands')
        except ValueError as exc:
            self._drop('/effort_controller/commands', str(exc))
            return
        self._accept_command(u, '/effort_controller/commands')

    def _on_joint_command(self, msg: JointState) -> None:
        try:
            _, _, u = m.joint_state_to_arrays(msg, self.joint_names, require=('effort',))
        except ValueError as exc:
            self._drop('/joint_commands', str(exc).replace('/joint_states', '/joint_commands'))
            return
        self._accept_command(u, '/joint_commands')

    # ------------------------------------------------------------ stepping
    def _step(self, torque: np.ndarray) -> None:
        from ..core.validity import SimulationError

        self.torque = np.asarray(torque, dtype=np.float64)
        t0 = time.perf_counter()
        try:
            self.model_advance(self.torque, self.period_s)
        except SimulationError as exc:
            diag = getattr(exc, 'diagnosis', None)
            self._faulted = str(diag if diag is not None else exc)
            self.get_logger().error(
                f'the model left its validity at t = {self.t:.4f} s: {self._faulted}; '
                f'the plant stops: frozen position, zero velocity and effort, until ~/reset'
            )
            return
        finally:
            self._step_times.append(time.perf_counter() - t0)
        self.steps += 1
        self.t = self.steps * self.period_s

    def _pace(self) -> None:
        """Synchronous pacing: hold the next state until the wall clock allows it."""
        rtf = self._cfg['real_time_factor'] if self.pacing == 'synchronous' else 0.0
        if rtf <= 0.0:
            return
        now = time.monotonic()
        if self._pace_anchor is None:
            self._pace_anchor = (now, self.t)
            return
        due = self._pace_anchor[0] + (self.t - self._pace_anchor[1]) / rtf
        if now > due + PACING_SLIP_S:
            self._pace_anchor = (now, self.t)  # behind: run on from here, no burst
        elif due > now:
            time.sleep(min(due - now, MAX_PACING_SLEEP_S))

    def _stamp(self):
        return self.t if self.synchronous else self.get_clock().now()

    def _publish_state(self) -> None:
        t0 = time.perf_counter()
        stamp = self._stamp()
        # a publish that no reader has matched still costs ~30 µs (docs/performance.md,
        # "publish cost") and delivers nothing: the topics are volatile, so a reader that
        # matches later misses nothing it could have had (a count costs < 1 µs)
        if self._clock_pub is not None and self._clock_pub.get_subscription_count():
            self._clock_pub.publish(m.refill_clock(self._clock_msg, self.t))
        if self._faulted:
            # a stopped plant: nothing moves and no torque acts
            vel, eff = np.zeros(self.n), np.zeros(self.n)
        else:
            vel, eff = self.model_velocities(), self.torque
        self._js_pub.publish(
            m.refill_joint_state(self._js_msg, stamp, self.model_positions(), vel, eff)
        )
        self.publish_extras(stamp, self.steps)
        if self.synchronous and not self._faulted and not self._resetting:
            self._awaiting = True
            self._offered_again = False
            self._sent_wall = time.monotonic()
        self._publish_times.append(time.perf_counter() - t0)

    # free_run -----------------------------------------------------------
    def _on_tick(self) -> None:
        now = time.monotonic()
        if self._last_tick is not None:
            interval = now - self._last_tick
            self._intervals.append(interval)
            late = interval > 1.5 * self.period_s
        else:
            late = False
        self._last_tick = now
        if self._cmd_wall is not None and now - self._cmd_wall > self._cfg['torque_timeout_s']:
            if not self._torque_stale:
                self._torque_stale = True
                self.get_logger().warn(
                    f'no valid torque command for {now - self._cmd_wall:.3f} s '
                    f"(torque_timeout_s = {self._cfg['torque_timeout_s']} s): "
                    f'holding zero torque'
                )
            torque = np.zeros(self.n)
        else:
            torque = self._cmd if self._cmd is not None else np.zeros(self.n)
        if self._cmd is None:
            self._note_waiting()
        elif not self._faulted:
            self._step(torque)
        self._publish_state()
        busy = time.monotonic() - now
        if late or busy > self.period_s:
            self.overruns += 1
            self._window_overruns += 1
            self._worst_late = max(self._worst_late, (self._intervals[-1] if late else 0.0))
            self._worst_busy = max(self._worst_busy, busy)

    def _note_waiting(self) -> None:
        if not self._said_waiting:
            self._said_waiting = True
            self.get_logger().info(
                'waiting for the first torque command on /effort_controller/commands: '
                'the plant holds its initial state (time does not advance) until then'
            )

    # synchronous --------------------------------------------------------
    def _on_watch(self) -> None:
        if self._resetting:
            return
        now = time.monotonic()
        if self._faulted:
            if now - self._sent_wall > OFFER_PERIOD_S:  # keep showing the stopped plant
                self._publish_state()
                self._sent_wall = now
            return
        if not self._started:
            # first state once a controller is there (else it would be lost and the
            # start would wait for a timeout)
            if (
                self._cmd_sub.get_publisher_count() > 0
                and self._js_pub.get_subscription_count() > 0
            ):
                self._started = True
                self._publish_state()
            return
        if self._awaiting and self._cmd is None:
            # nothing commanded yet: the plant holds its initial state; offer it again
            if now - self._sent_wall > min(self._cfg['answer_timeout_s'], OFFER_PERIOD_S):
                self._note_waiting()
                self._publish_state()
            return
        if self._awaiting and now - self._sent_wall > self._cfg['answer_timeout_s']:
            self.answer_timeouts += 1
            self._window_timeouts += 1
            controllers = self._cmd_sub.get_publisher_count()
            wait = self._cfg['on_answer_timeout'] == 'wait'
            action = (
                'offering it again and waiting' if wait else 'advancing one period with zero torque'
            )
            if self._stalled_since is None:
                self._stalled_since = self._sent_wall
            # why, in the user's terms: no controller at all, or one that does not answer
            cause = (
                'no controller: nothing publishes /effort_controller/commands (start '
                'pid_controller)'
                if controllers == 0
                else f'{controllers} publisher(s) on /effort_controller/commands, none '
                f'answering: a pid_controller waiting for its first reference (publish '
                f'one on /pid_controller/reference) or a stalled controller'
            )
            self._stall_log(
                self.get_logger().warn,
                'none' if controllers == 0 else 'silent',
                f'{self.pacing}: no torque command answered the state at t = '
                f'{self.t:.4f} s for {now - self._stalled_since:.1f} s '
                f"(answer_timeout_s = {self._cfg['answer_timeout_s']} s, "
                f'{self.answer_timeouts} timeouts in all): {cause}; {action} '
                f'(this line at most every {STALL_LOG_PERIOD_S:g} s)',
            )
            self._pace_anchor = None
            if wait:
                self._republished += 1
                self._publish_state()
            else:
                self._awaiting = False
                self._step(np.zeros(self.n))
                self._publish_state()

    # ------------------------------------------------------------ reset, diagnostics
    def _on_reset(self, request, response):
        self.model_reset()
        self.steps, self.t = 0, 0.0
        self.torque = np.zeros(self.n)
        self._cmd, self._cmd_wall = None, None
        self._pipeline.clear()
        self._faulted = None
        self._awaiting = False
        self._republished = self._dups_expected = 0
        self._said_waiting = False
        self._pace_anchor = None
        response.success = True
        response.message = f'{self.describe_model()}: back to the initial state, t = 0'
        if self._ctrl_reset is not None and self._ctrl_reset.service_is_ready():
            # answers to states before the reset are ignored until the controller
            # confirms that its integral and cached command are cleared
            self._resetting = True
            self._reset_wall = time.monotonic()
            future = self._ctrl_reset.call_async(Trigger.Request())
            future.add_done_callback(self._on_controller_reset)
            self._reset_timer = self.create_timer(
                CONTROLLER_RESET_TIMEOUT_S, self._on_controller_reset_timeout, clock=steady_clock()
            )
            response.message += f'; resetting the controller ({self._ctrl_reset.srv_name})'
        else:
            self._resume_after_reset()
        self.get_logger().info(response.message)
        return response

    def _on_controller_reset(self, future) -> None:
        if not self._resetting:
            return
        try:
            res = future.result()
            text = f'controller reset: {res.message}' if res is not None else 'no answer'
        except Exception as exc:  # the service went away meanwhile
            text = f'controller reset failed: {exc}'
        self.get_logger().info(text)
        self._resume_after_reset()

    def _on_controller_reset_timeout(self) -> None:
        if self._resetting:
            self.get_logger().warn(
                f'the controller did not confirm its reset within '
                f'{CONTROLLER_RESET_TIMEOUT_S} s: resuming without it'
            )
            self._resume_after_reset()

    def _resume_after_reset(self) -> None:
        if self._reset_timer is not None:  # one-shot
            self.destroy_timer(self._reset_timer)
            self._reset_timer = None
        self._resetting = False
        self._cmd, self._cmd_wall = None, None
        if self.synchronous and self._started:
            self._publish_state()  # a fresh state for a fresh answer

    def _stats_reset(self, now: float) -> None:
        self._win_wall, self._win_t = now, getattr(self, 't', 0.0)
        self._intervals = []
        self._step_times = []
        self._publish_times = []
        self._wait_times = []
        self._last_tick = getattr(self, '_last_tick', None)
        self._window_overruns = 0
        self._window_timeouts = 0
        self._worst_late = 0.0
        self._worst_busy = 0.0

    def loop_statistics(self, now: float) -> dict:
        """Statistics of the current window (see :meth:`_on_diagnostics`)."""
        wall = max(now - self._win_wall, 1e-9)

        def mean_us(v):
            return float(np.mean(v) * 1e6) if v else 0.0

        st = np.asarray(self._step_times) if self._step_times else np.zeros(1)
        return {
            'pacing': self.pacing,
            'sim_time_s': self.t,
            'steps': self.steps,
            'window_s': wall,
            'real_time_factor': (self.t - self._win_t) / wall,
            'target_real_time_factor': (
                self._cfg['real_time_factor']
                if self.pacing == 'synchronous'
                else (0.0 if self.pacing == 'lockstep' else 1.0)
            ),
            'steps_per_s': (self.t - self._win_t) / self.period_s / wall,
            'overruns_total': self.overruns,
            'overruns_window': self._window_overruns,
            **jitter_us(self._intervals, self.period_s),
            'step_mean_us': float(st.mean() * 1e6),
            'step_max_us': float(st.max() * 1e6),
            'publish_mean_us': mean_us(self._publish_times),
            'answer_wait_mean_us': mean_us(self._wait_times),
            'transport_delay_periods': self._delay_k,
            'answer_timeouts_total': self.answer_timeouts,
            'dropped_commands_total': self.dropped_commands,
            'clamped_commands_total': self.clamped_commands,
            'torque_stale': self._torque_stale,
            'faulted': self._faulted or '',
        }

    def _on_diagnostics(self) -> None:
        now = time.monotonic()
        s = self.loop_statistics(now)
        level, text = 0, 'ok'
        warning = None if self._faulted else self.model_warning()
        if self._faulted:
            level, text = (
                2,
                (
                    f'faulted (model left validity): {self._faulted}; stopped, '
                    f'zero velocity and effort published; call ~/reset'
                ),
            )
        elif warning:
            level, text = 1, warning
        elif self._torque_stale:
            level, text = 1, 'torque commands stale: holding zero torque'
        elif self._window_timeouts:
            level, text = 1, f'{self._window_timeouts} answer timeout(s)'
        elif self._window_overruns:
            level, text = 1, f'{self._window_overruns} overrun(s)'
        if self._window_overruns:
            self.get_logger().warn(
                f'free_run: {self._window_overruns} overrun(s) in the last {s["window_s"]:.2f} s '
                f'(worst tick interval {self._worst_late * 1e3:.2f} ms, worst tick '
                f'{self._worst_busy * 1e3:.2f} ms, period {self.period_s * 1e3:.3f} ms); '
                f'real-time factor {s["real_time_factor"]:.3f}; {self.overruns} in total'
            )
        self._diag_pub.publish(
            m.diagnostic_array(
                self.get_clock().now(), f'{self.get_name()}: loop', self.get_name(), level, text, s
            )
        )
        self._stats_reset(now)
