"""The hardware side of the topic contract, shared by ``gripper_sim`` and ``dc_motor_driver``.

:class:`HardwareNode` is everything a joint-torque driven plant needs to be
swappable (docs/interfaces.md, "Hardware side"): it publishes ``/joint_states``,
receives torques on ``/effort_controller/commands`` (and, optionally, by
name on ``/joint_commands``), validates them, and paces the plant in one of
two modes:

``realtime``
    A steady (wall-clock) timer at ``state_rate_hz``; each tick advances the
    plant by one period with the last valid torque held (zero-order hold).
    Each tick's interval and compute time are measured; a tick that starts
    more than half a period late or whose step takes longer than a period is
    an *overrun*. Every overrun is counted and reported on ``/diagnostics``
    (with the achieved real-time factor and jitter percentiles) and in a
    throttled warning. A torque stream that goes stale for
    ``torque_timeout_s`` makes the plant hold zero torque, with a warning.

``lockstep``
    Simulated time: publish ``/clock`` and the state, wait for the torque
    command that answers it (the first valid one received after the state
    was published), then advance one period. No answer within
    ``lockstep_timeout_s`` (wall time) is reported as a warning and on
    ``/diagnostics`` and the state is published again (``lockstep_on_timeout:
    wait``, the default: simulated time stands still until a controller
    answers, so a restarted controller resumes the loop) or the plant is
    advanced with zero torque (``zero_torque``). Never silently skipped.

In both modes the plant holds its initial state (time does not advance)
until the first valid torque command after start-up or ``~/reset``: a
controller that has no reference yet does not answer, and the object is not
left to fall meanwhile.

A subclass provides the plant: :meth:`model_advance`, :meth:`model_reset`,
:meth:`model_positions`, :meth:`model_velocities`, and may publish more per
step in :meth:`publish_extras`.
"""

from __future__ import annotations

import math
import time
from typing import Optional, Sequence

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from . import messages as m
from .node_support import (DEFAULT_JOINT_NAMES, ParamSpec, Throttle, accept, declare,
                           param_values, refuse, steady_clock)

PACING_MODES = ('realtime', 'lockstep')
LOCKSTEP_ON_TIMEOUT = ('wait', 'zero_torque')

JOINT_STATES_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
COMMAND_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)

HARDWARE_SPECS = (
    ParamSpec('joint_names', list(DEFAULT_JOINT_NAMES),
              'Joint names, right finger first (docs/interfaces.md)', read_only=True),
    ParamSpec('pacing', 'realtime',
              "'realtime' (wall-clock timer at state_rate_hz) or 'lockstep' "
              "(simulated time on /clock, one period per answered state)",
              read_only=True, additional="one of: realtime, lockstep"),
    ParamSpec('state_rate_hz', 1000.0,
              'Control/state rate, Hz: one /joint_states per period', 1.0, 100000.0,
              read_only=True),
    ParamSpec('torque_timeout_s', 0.1,
              'realtime: hold zero torque when no valid command arrived for this long '
              '(wall time), s', 1e-4, 3600.0),
    ParamSpec('lockstep_timeout_s', 1.0,
              'lockstep: report a state left unanswered this long (wall time), s',
              1e-3, 3600.0),
    ParamSpec('lockstep_on_timeout', 'wait',
              "lockstep, after a timeout: 'wait' (publish the state again, time stands "
              "still) or 'zero_torque' (advance one period with zero torque)",
              additional='one of: wait, zero_torque'),
    ParamSpec('max_abs_torque', 500.0,
              'Commands with any |torque| above this, N·m, are dropped', 1e-6, 1e9),
    ParamSpec('diagnostics_period_s', 1.0,
              'Period of /diagnostics and of the loop-statistics window (wall), s',
              0.01, 3600.0, read_only=True),
)


class HardwareNode(Node):
    """Pacing, torque input, watchdogs and diagnostics of a joint-torque plant.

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
        self.period_s = 1.0 / p['state_rate_hz']
        self._cfg = p
        self.build_model(p)
        self._log = Throttle(1.0)

        # loop state
        self.t = 0.0
        self.steps = 0
        self.torque = np.zeros(self.n)            # held over the next period
        self._cmd: Optional[np.ndarray] = None     # last valid command
        self._cmd_wall: Optional[float] = None
        self._torque_stale = False
        self._faulted: Optional[str] = None
        self._awaiting = False
        self._sent_wall = 0.0
        self._republished = 0
        self._dups_expected = 0
        self._started = False
        self._said_waiting = False
        self.lockstep_timeouts = 0
        self.dropped_commands = 0
        self.overruns = 0
        self._stats_reset(time.monotonic())

        self._js_pub = self.create_publisher(JointState, '/joint_states', JOINT_STATES_QOS)
        self._clock_pub = (self.create_publisher(Clock, '/clock', CLOCK_QOS)
                           if self.pacing == 'lockstep' else None)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._cmd_sub = self.create_subscription(
            Float64MultiArray, '/effort_controller/commands', self._on_command, COMMAND_QOS)
        self.create_subscription(JointState, '/joint_commands', self._on_joint_command,
                                 COMMAND_QOS)
        self.create_service(Trigger, '~/reset', self._on_reset)
        wall = steady_clock()
        if self.pacing == 'realtime':
            self.create_timer(self.period_s, self._on_tick, clock=wall)
        else:
            self.create_timer(0.02, self._on_lockstep_watch, clock=wall)
        self.create_timer(p['diagnostics_period_s'], self._on_diagnostics, clock=wall)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.get_logger().info(
            f'{self.describe_model()}; pacing {self.pacing} at {1.0 / self.period_s:g} Hz; '
            f'joints {self.joint_names}')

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
            return f"pacing = {v['pacing']!r}: must be one of {PACING_MODES}"
        if v['lockstep_on_timeout'] not in LOCKSTEP_ON_TIMEOUT:
            return (f"lockstep_on_timeout = {v['lockstep_on_timeout']!r}: must be one of "
                    f"{LOCKSTEP_ON_TIMEOUT}")
        if len(v['joint_names']) != 2 or len(set(v['joint_names'])) != 2:
            return f"joint_names = {list(v['joint_names'])!r}: need two distinct names"
        return self.check_model_values(v)

    def _on_set_parameters(self, params):
        values = param_values(self, [s.name for s in self._specs], params)
        reason = self._check_values(values)
        if reason:
            self.get_logger().warn(f'parameter update refused: {reason}')
            return refuse(reason)
        self._cfg = values
        self.apply_model_values(values)
        return accept()

    # ------------------------------------------------------------ input
    def _accept_command(self, u: np.ndarray, source: str) -> None:
        lim = self._cfg['max_abs_torque']
        try:
            m.check_within(u, [-lim] * self.n, [lim] * self.n, source, self.joint_names,
                           ' N·m')
        except ValueError as exc:
            self._drop(source, str(exc))
            return
        now = time.monotonic()
        if self._torque_stale:
            self._torque_stale = False
            self.get_logger().info(f'{source}: torque commands resumed')
        if (self.pacing == 'lockstep' and self._dups_expected > 0 and self._cmd is not None
                and np.array_equal(u, self._cmd)):
            # the controller's second answer to a state we published twice
            self._dups_expected -= 1
            return
        self._cmd, self._cmd_wall = u, now
        if self.pacing == 'lockstep' and self._awaiting and not self._faulted:
            self._awaiting = False
            self._dups_expected = self._republished
            self._republished = 0
            self._step(u)
            self._publish_state()

    def _drop(self, source: str, reason: str) -> None:
        self.dropped_commands += 1
        kept = 'none yet' if self._cmd is None else np.array2string(self._cmd, precision=4)
        self._log(self.get_logger().warn, 'drop:' + source,
                  f'dropped a command on {source}: {reason}; keeping the last valid torques '
                  f'({kept} N·m)')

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
                f'the state is frozen at the last valid step until ~/reset')
            return
        finally:
            self._step_times.append(time.perf_counter() - t0)
        self.steps += 1
        self.t = self.steps * self.period_s

    def _stamp(self):
        return self.t if self.pacing == 'lockstep' else self.get_clock().now()

    def _publish_state(self) -> None:
        stamp = self._stamp()
        if self._clock_pub is not None:
            self._clock_pub.publish(m.clock_msg(self.t))
        self._js_pub.publish(m.arrays_to_joint_state(
            stamp, self.joint_names, self.model_positions(), self.model_velocities(),
            self.torque))
        self.publish_extras(stamp, self.steps)
        if self.pacing == 'lockstep' and not self._faulted:
            self._awaiting = True
            self._sent_wall = time.monotonic()

    # realtime -----------------------------------------------------------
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
                    f'holding zero torque')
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
                'the plant holds its initial state (time does not advance) until then')

    # lockstep -----------------------------------------------------------
    def _on_lockstep_watch(self) -> None:
        if self._faulted:
            return
        now = time.monotonic()
        if not self._started:
            # first state once a controller is there (else it would be lost and the
            # start would wait for a timeout)
            if (self._cmd_sub.get_publisher_count() > 0
                    and self._js_pub.get_subscription_count() > 0):
                self._started = True
                self._publish_state()
            return
        if self._awaiting and self._cmd is None:
            # nothing commanded yet: the plant holds its initial state; offer it again
            if now - self._sent_wall > min(self._cfg['lockstep_timeout_s'], 0.2):
                self._note_waiting()
                self._publish_state()
            return
        if self._awaiting and now - self._sent_wall > self._cfg['lockstep_timeout_s']:
            self.lockstep_timeouts += 1
            self._window_timeouts += 1
            controllers = self._cmd_sub.get_publisher_count()
            action = ('publishing it again and waiting'
                      if self._cfg['lockstep_on_timeout'] == 'wait'
                      else 'advancing one period with zero torque')
            self._log(self.get_logger().warn, 'lockstep-timeout',
                      f'lockstep: no torque command answered the state at t = {self.t:.4f} s '
                      f"within lockstep_timeout_s = {self._cfg['lockstep_timeout_s']} s "
                      f'(timeout #{self.lockstep_timeouts}; {controllers} publisher(s) on '
                      f'/effort_controller/commands); {action}')
            if self._cfg['lockstep_on_timeout'] == 'wait':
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
        self._faulted = None
        self._awaiting = False
        self._republished = self._dups_expected = 0
        self._said_waiting = False
        response.success = True
        response.message = f'{self.describe_model()}: back to the initial state, t = 0'
        self.get_logger().info(response.message)
        if self.pacing == 'lockstep' and self._started:
            self._publish_state()
        return response

    def _stats_reset(self, now: float) -> None:
        self._win_wall, self._win_t = now, getattr(self, 't', 0.0)
        self._intervals = []
        self._step_times = []
        self._last_tick = getattr(self, '_last_tick', None)
        self._window_overruns = 0
        self._window_timeouts = 0
        self._worst_late = 0.0
        self._worst_busy = 0.0

    def loop_statistics(self, now: float) -> dict:
        """Statistics of the current window (see :meth:`_on_diagnostics`)."""
        wall = max(now - self._win_wall, 1e-9)
        iv = np.asarray(self._intervals) if self._intervals else np.zeros(0)
        jit = np.abs(iv - self.period_s) if iv.size else np.zeros(1)
        st = np.asarray(self._step_times) if self._step_times else np.zeros(1)
        return {
            'pacing': self.pacing, 'sim_time_s': self.t, 'steps': self.steps,
            'window_s': wall, 'real_time_factor': (self.t - self._win_t) / wall,
            'steps_per_s': (self.t - self._win_t) / self.period_s / wall,
            'overruns_total': self.overruns, 'overruns_window': self._window_overruns,
            'jitter_p50_us': float(np.percentile(jit, 50) * 1e6),
            'jitter_p99_us': float(np.percentile(jit, 99) * 1e6),
            'jitter_max_us': float(jit.max() * 1e6),
            'step_mean_us': float(st.mean() * 1e6), 'step_max_us': float(st.max() * 1e6),
            'lockstep_timeouts_total': self.lockstep_timeouts,
            'dropped_commands_total': self.dropped_commands,
            'torque_stale': self._torque_stale, 'faulted': self._faulted or '',
        }

    def _on_diagnostics(self) -> None:
        now = time.monotonic()
        s = self.loop_statistics(now)
        level, text = 0, 'ok'
        if self._faulted:
            level, text = 2, f'model left validity: {self._faulted}'
        elif self._torque_stale:
            level, text = 1, 'torque commands stale: holding zero torque'
        elif self._window_timeouts:
            level, text = 1, f'{self._window_timeouts} lockstep timeout(s)'
        elif self._window_overruns:
            level, text = 1, f'{self._window_overruns} overrun(s)'
        if self._window_overruns:
            self.get_logger().warn(
                f'realtime: {self._window_overruns} overrun(s) in the last {s["window_s"]:.2f} s '
                f'(worst tick interval {self._worst_late * 1e3:.2f} ms, worst tick '
                f'{self._worst_busy * 1e3:.2f} ms, period {self.period_s * 1e3:.3f} ms); '
                f'real-time factor {s["real_time_factor"]:.3f}; {self.overruns} in total')
        self._diag_pub.publish(m.diagnostic_array(
            self.get_clock().now(), f'{self.get_name()}: loop', self.get_name(), level, text, s))
        self._stats_reset(now)
