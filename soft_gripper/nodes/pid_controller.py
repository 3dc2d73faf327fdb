"""``pid_controller``: the joint PID of the paper, on the contract's topics.

Subscribes ``/joint_states`` (matched by name) and ``/pid_controller/reference``
(desired angles, rad, joint order), publishes ``/effort_controller/commands``
(torques, N·m) and ``/pid_controller/controller_state`` (see
:func:`soft_gripper.nodes.messages.controller_state`). The law is the core's
:class:`soft_gripper.core.pid.Pid` (docs/model.md M15), one step per joint state:

* every valid joint state is answered by exactly one command (what the
  simulator's synchronous pacing relies on); the very same state offered
  again (same stamp, positions and velocities) is answered with the same
  command, without integrating twice;
* the sample time is the difference of the states' stamps (clamped to
  ``max_dt_s``); a stamp that goes back, or a different state with the same
  stamp (a simulator reset), resets the integral;
* the output saturates at ``u_clamp`` (default 500 N·m, the simulator's
  ``max_abs_torque``) with anti-windup: the integral stops growing while the
  output is clamped (control_toolbox's behaviour);
* ``~/reset`` (std_srvs/Trigger; the simulator's ``~/reset`` calls it)
  clears the integral and the cached command and keeps the reference;
* with ``wait_for_reference`` (default) nothing is commanded before the
  first valid reference, and the start-up line says so; the latest joint
  state is then answered at once. A restarted controller is a new one: it
  waits for a reference again (a sequencer republishes its reference twice a
  second), or starts from ``initial_reference`` with
  ``wait_for_reference:=false``. Each new accepted reference is logged (a
  stream of them: one line a second, counting the others);
* a joint state older than ``joint_state_timeout_s`` (wall time: a stopped
  simulator also stops simulated time) stops the commands, with a warning,
  until joint states come back (a controller that never commanded has
  nothing to stop and says nothing).

Parameters (control_toolbox naming, per joint): ``gains.<joint>.<field>`` for
every field of the core's :class:`~soft_gripper.core.params.PidGains` -- ``p``,
``i``, ``d``, ``i_clamp`` (integral limit, rad·s, ``.inf`` for none),
``u_clamp`` (|u| limit, N·m, ``.inf`` for none), ``antiwindup`` -- with the
field's unit, bounds and doc as the description and :class:`PidGains` as the
one check; ``limits.<joint>.min_position`` / ``.max_position`` (rad) bound the
accepted references. An invalid update is refused with its reason (naming
the parameter) and nothing changes, its stored type included; an integer
given for a double is stored as that double. ``/diagnostics`` carries the
callback's cost once a second.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Optional

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from ..core.params import ParameterError, PidGains
from ..core.pid import Pid
from . import messages as m
from .node_support import (
    DEFAULT_JOINT_NAMES,
    ParamSpec,
    Throttle,
    accept,
    declare,
    param_values,
    refuse,
    run,
    steady_clock,
)

#: The node's default gains: the paper's, with the output limit at gripper_sim's
#: max_abs_torque (500 N·m, so that the controller saturates before the plant clamps)
#: and anti-windup on (control_toolbox's behaviour).
NODE_GAINS = PidGains(u_clamp=500.0, antiwindup=True)
JOINT_LIMIT_RAD = math.radians(30.0)

from .contract import COMMAND_QOS  # noqa: E402  (the contract's profiles)
from .contract import STATE_SUBSCRIBE_QOS as JOINT_STATES_QOS  # noqa: E402


def _gain_spec(joint: str, f: dataclasses.Field) -> ParamSpec:
    """``gains.<joint>.<field>`` from a PidGains field: its doc, unit and bounds."""
    meta = f.metadata
    if meta['unit'] is None:
        what = 'true or false'
    else:
        bound = f"{'>' if meta['lo_open'] else '>='} {meta['lo']:g}"
        what = f"{meta['unit']}, {bound}{'; .inf: none' if meta.get('inf_ok') else ''}"
    return ParamSpec(
        f'gains.{joint}.{f.name}', getattr(NODE_GAINS, f.name), f"{joint}: {meta['doc']} ({what})"
    )


def _joint_specs(joint: str):
    lim = f'limits.{joint}.'
    return tuple(_gain_spec(joint, f) for f in dataclasses.fields(PidGains)) + (
        ParamSpec(
            lim + 'min_position',
            -JOINT_LIMIT_RAD,
            f'Lowest reference accepted for {joint}, rad',
            -math.pi,
            math.pi,
        ),
        ParamSpec(
            lim + 'max_position',
            JOINT_LIMIT_RAD,
            f'Highest reference accepted for {joint}, rad',
            -math.pi,
            math.pi,
        ),
    )


COMMON_SPECS = (
    ParamSpec(
        'joint_names', list(DEFAULT_JOINT_NAMES), 'Joint names, right finger first', read_only=True
    ),
    ParamSpec(
        'initial_reference',
        [0.0, 0.0],
        'Reference before any message on /pid_controller/reference, rad',
        read_only=True,
    ),
    ParamSpec(
        'wait_for_reference',
        True,
        'Do not command before the first valid reference (else start from initial_reference)',
        read_only=True,
    ),
    ParamSpec(
        'joint_state_timeout_s',
        0.5,
        'Stop commanding when no valid joint state arrived for this long (wall), s',
        1e-3,
        3600.0,
    ),
    ParamSpec(
        'max_dt_s',
        0.05,
        'Largest sample time used by the integral (longer gaps are clamped), s',
        1e-6,
        10.0,
    ),
    ParamSpec(
        'nominal_dt_s',
        0.001,
        'Sample time of the first state after a start or reset, s',
        1e-6,
        10.0,
    ),
    ParamSpec(
        'controller_state_decimation',
        10,
        'Publish controller_state on every Nth joint state (0: never; 10 = 100 Hz '
        'of a 1 kHz loop, off the loop\'s critical path)',
        0,
        1000000,
    ),
)


class PidControllerNode(Node):
    """The PID node; see the module docstring."""

    #: works from the joint states' stamps alone (watchdogs on the steady clock): no
    #: /clock subscription unless use_sim_time is set (node_support.follow_sim_clock)
    follows_clock = False

    def __init__(self, **kwargs):
        super().__init__('pid_controller', **kwargs)
        base = declare(self, COMMON_SPECS)
        self.joint_names = list(base['joint_names'])
        if len(self.joint_names) != 2 or len(set(self.joint_names)) != 2:
            raise ValueError(f'joint_names = {self.joint_names!r}: need two distinct names')
        self._specs = COMMON_SPECS + tuple(s for j in self.joint_names for s in _joint_specs(j))
        values = dict(base, **declare(self, self._specs[len(COMMON_SPECS) :]))
        gains, lo, hi = self._build(values)  # raises at start-up on bad values
        self.pid = Pid(gains, n=2)
        self._lo, self._hi = lo, hi
        self._cfg = values
        ref = m.check_within(
            m._finite_vector(values['initial_reference'], 'initial_reference', 2),
            lo,
            hi,
            'initial_reference',
            self.joint_names,
            ' rad',
        )
        self.reference = ref
        self._have_reference = not values['wait_for_reference']
        self._pending: Optional[JointState] = None
        self._log = Throttle(1.0)
        self._last_stamp: Optional[float] = None
        self._last_key: Optional[tuple] = None
        self._last_cmd: Optional[np.ndarray] = None
        self._busy: list = []
        self._last_js_wall: Optional[float] = None
        self._stale = False
        self._count = 0
        self.answered = 0

        self._cmd_pub = self.create_publisher(
            Float64MultiArray, '/effort_controller/commands', COMMAND_QOS
        )
        self._state_pub = self.create_publisher(
            Float64MultiArray, '/pid_controller/controller_state', 10
        )
        self.create_subscription(
            JointState, '/joint_states', self._on_joint_state, JOINT_STATES_QOS
        )
        self.create_subscription(
            Float64MultiArray, '/pid_controller/reference', self._on_reference, COMMAND_QOS
        )
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_timer(0.05, self._on_watchdog, clock=steady_clock())
        self.create_timer(1.0, self._on_diagnostics, clock=steady_clock())
        self.add_on_set_parameters_callback(self._on_set_parameters)
        g = self.pid.gains[0]
        if self._have_reference:
            start = (
                f'reference {np.degrees(self.reference).round(3).tolist()} deg '
                f'(initial_reference): commanding'
            )
        else:  # the one line that says what a (re)started controller waits for
            start = (
                'waiting for a reference on /pid_controller/reference: nothing is '
                'commanded until one arrives (or start with wait_for_reference:=false '
                'and initial_reference)'
            )
        self.get_logger().info(
            f'pid_controller: joints {self.joint_names}, gains p={g.p} '
            f'i={g.i} d={g.d} (first joint); {start}'
        )

    # ------------------------------------------------------------ parameters
    def _build(self, v: dict):
        """PidGains per joint and the joint limits from parameter values (raises ValueError).

        The gains' one check is PidGains' own (the values arrive typed: rclpy
        checked the declared type, integers became doubles before).
        """
        gains, lo, hi = [], [], []
        for j in self.joint_names:
            g = f'gains.{j}.'
            try:
                gains.append(
                    PidGains(**{f.name: v[g + f.name] for f in dataclasses.fields(PidGains)})
                )
            except ParameterError as exc:  # the same field name: only the prefix differs
                raise ValueError(
                    f'{g}{exc.key.split(".")[-1]} = {exc.value!r}: {exc.reason}'
                ) from None
            a, b = v[f'limits.{j}.min_position'], v[f'limits.{j}.max_position']
            if not a < b:
                raise ValueError(f'limits.{j}: min_position {a!r} must be below max_position {b!r}')
            lo.append(float(a))
            hi.append(float(b))
        return gains, np.array(lo), np.array(hi)

    def _on_set_parameters(self, params):
        values = param_values(self, [s.name for s in self._specs], params)
        try:
            gains, lo, hi = self._build(values)
        except ValueError as exc:
            reason = str(exc)
            self.get_logger().warn(f'parameter update refused: {reason}')
            return refuse(reason)
        if np.any(self.reference < lo) or np.any(self.reference > hi):
            reason = (
                f'the current reference {self.reference.tolist()} rad would be outside '
                f'the new limits [{lo.tolist()}, {hi.tolist()}] rad'
            )
            self.get_logger().warn(f'parameter update refused: {reason}')
            return refuse(reason)
        self.pid.set_gains(gains)
        self._lo, self._hi, self._cfg = lo, hi, values
        changed = ', '.join(f'{p.name}={p.value!r}' for p in params)
        self.get_logger().info(f'parameters updated: {changed}')
        return accept()

    # ------------------------------------------------------------ callbacks
    def _on_reference(self, msg: Float64MultiArray) -> None:
        try:
            ref = m.float64_array(msg, 2, '/pid_controller/reference')
            ref = m.check_within(
                ref, self._lo, self._hi, '/pid_controller/reference', self.joint_names, ' rad'
            )
        except ValueError as exc:
            self._log(
                self.get_logger().warn,
                'reference',
                f'refused a reference: {exc}; keeping {self.reference.tolist()} rad',
            )
            return
        old, self.reference = self.reference, ref
        if not self._have_reference:
            self._have_reference = True
            self.get_logger().info(
                f'first reference {np.degrees(ref).round(3).tolist()} deg: commanding'
            )
            if self._pending is not None:  # answer the state that is waiting
                msg, self._pending = self._pending, None
                self._on_joint_state(msg)
        elif not np.array_equal(ref, old):  # every new one (a stream: one line a second)
            self._log(
                self.get_logger().info,
                'reference accepted',
                f'reference {np.degrees(ref).round(3).tolist()} deg accepted (was '
                f'{np.degrees(old).round(3).tolist()} deg)',
            )

    def _on_joint_state(self, msg: JointState) -> None:
        try:
            q, qd, _ = m.joint_state_to_arrays(
                msg, self.joint_names, require=('position', 'velocity')
            )
        except ValueError as exc:
            self._log(self.get_logger().warn, 'joint_state', f'dropped a joint state: {exc}')
            return
        self._last_js_wall = time.monotonic()
        if not self._have_reference:
            self._pending = msg
            return
        if self._stale:
            self._stale = False
            self.get_logger().info('joint states are back: commanding again')
        t0 = time.perf_counter()
        stamp = m.time_to_seconds(msg.header.stamp)
        key = (stamp, q.tobytes(), qd.tobytes())
        if key == self._last_key and self._last_cmd is not None:
            u = self._last_cmd  # the same state, offered again
        else:
            if self._last_stamp is None:
                dt = self._cfg['nominal_dt_s']
            elif stamp <= self._last_stamp:
                self.get_logger().info(
                    f'joint-state time went back ({self._last_stamp:.4f} s -> {stamp:.4f} s) '
                    f'or a different state came with the same stamp (a plant reset): '
                    f'resetting the integral'
                )
                self.pid.reset()
                dt = self._cfg['nominal_dt_s']
            else:
                dt = min(stamp - self._last_stamp, self._cfg['max_dt_s'])
            u = self.pid.step(q - self.reference, qd, dt)
            self._last_stamp, self._last_key = stamp, key
        self._last_cmd = u
        self._cmd_pub.publish(m.make_float64_multiarray(u))
        self.answered += 1
        dec = self._cfg['controller_state_decimation']
        self._count += 1
        if dec and self._count % dec == 0:
            self._state_pub.publish(
                m.controller_state(self.joint_names, self.reference, q, qd, q - self.reference, u)
            )
        self._busy.append(time.perf_counter() - t0)

    def _on_reset(self, request, response):
        """Clear the integral and the cached command; keep the reference."""
        self.pid.reset()
        self._last_stamp = self._last_key = self._last_cmd = None
        response.success = True
        response.message = (
            f'pid_controller: integral and cached command cleared; reference '
            f'kept at {np.degrees(self.reference).round(3).tolist()} deg'
        )
        self.get_logger().info(response.message)
        return response

    def _on_diagnostics(self) -> None:
        busy = self._busy
        self._busy = []
        values = {
            'answered_total': self.answered,
            'callbacks_window': len(busy),
            'callback_mean_us': float(np.mean(busy) * 1e6) if busy else 0.0,
            'callback_max_us': float(np.max(busy) * 1e6) if busy else 0.0,
            'integral': np.array2string(self.pid.integral, precision=6),
            'stale': self._stale,
        }
        level, text = (1, 'joint states stale: not commanding') if self._stale else (0, 'ok')
        self._diag_pub.publish(
            m.diagnostic_array(
                self.get_clock().now(),
                'pid_controller: loop',
                'pid_controller',
                level,
                text,
                values,
            )
        )

    def _on_watchdog(self) -> None:
        # nothing to stop before the first command (waiting for a reference, or no state yet)
        if self._last_js_wall is None or self._stale or not self.answered:
            return
        age = time.monotonic() - self._last_js_wall
        if age > self._cfg['joint_state_timeout_s']:
            self._stale = True
            self.get_logger().warn(
                f'no valid /joint_states for {age:.3f} s (joint_state_timeout_s = '
                f"{self._cfg['joint_state_timeout_s']} s): stopped commanding"
            )


def main(args=None) -> int:
    """Console script ``pid_controller``."""
    return run(PidControllerNode, args=args)


if __name__ == '__main__':
    raise SystemExit(main())
