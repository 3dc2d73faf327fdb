"""``grasp_sequencer``: plays a sequence of desired joint angles on the ROS clock.

Loads ``config/sequences/<sequence>.yaml`` (default Table II: eight motions,
1.0 s each, degrees in ``_deg`` keys), waits until a controller subscribes to
``/pid_controller/reference`` and the plant publishes ``/joint_states``, then
publishes motion k at ``t0 + sum(hold[:k])`` of the node's clock — simulated
time when a simulator publishes ``/clock`` (it switches to it by itself, see
:func:`~soft_gripper.nodes.node_support.follow_sim_clock`; an explicit
``use_sim_time`` is respected), so it follows a synchronous simulator at
whatever speed it runs. It watches ``/joint_states`` to report,
per motion, the angles reached at the end of the motion and when they settled
to within ``settle_tolerance_deg``, prints that summary and exits 0.

Machine-readable lines on stdout (the demo and the tests parse them)::

    motion 1/8 start t=0.000000 s reference_deg 6.000000 6.000000
    summary motion 1/8 desired_deg 6.000 6.000 reached_deg 5.460 5.460 error_deg -0.540 -0.540 settle_s 0.059

When the plant lets go of the object (``gripper_sim`` with ``on_grasp_loss: release``
says ``object released at t = ... s`` on ``/diagnostics``, t on the plant's clock), the
summary lines of the motions that end after it carry ``object_released_at_s T`` (T since
the sequence's start): their angles are those of the fingers without the object.  The
WARN comes at the plant's diagnostics period (wall): a release in the last such period of
the sequence may not be marked.
"""

from __future__ import annotations

import math
import re
from typing import List, Optional

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from . import messages as m
from .contract import COMMAND_QOS as REFERENCE_QOS  # noqa: E402  (the contract's profile)
from .node_support import (
    DEFAULT_JOINT_NAMES,
    ParamSpec,
    Throttle,
    declare,
    run,
    steady_clock,
    switch_to_sim_clock,
)

#: The current reference is published again this often (wall time), so that a
#: controller restarted in the middle of a motion picks it up.
REPUBLISH_S = 0.5
#: The plant's release note on /diagnostics (core.hardware.SimulatedGripper.release_text).
RELEASED_RE = re.compile(r'object released at t = ([-0-9.e+]+) s')

SPECS = (
    ParamSpec(
        'sequence',
        'table2',
        'Sequence name (config/sequences/<name>.yaml) or YAML path',
        read_only=True,
    ),
    ParamSpec(
        'hold_s',
        0.0,
        'Override every motion\'s hold, s (0: as in the file)',
        0.0,
        1e6,
        read_only=True,
    ),
    ParamSpec(
        'joint_names', list(DEFAULT_JOINT_NAMES), 'Joint names, right finger first', read_only=True
    ),
    ParamSpec(
        'wait_for_controller_s',
        60.0,
        'Give up (exit 1) if no subscriber on the reference topic within this, s',
        0.1,
        1e6,
        read_only=True,
    ),
    ParamSpec(
        'stalled_clock_timeout_s',
        30.0,
        'Give up (exit 1) if the clock stands still this long during the sequence (wall time), s',
        0.1,
        1e6,
        read_only=True,
    ),
    ParamSpec(
        'settle_tolerance_deg',
        2.0,
        'Tolerance of the "settled" time in the summary, deg',
        0.0,
        90.0,
        read_only=True,
    ),
)


class GraspSequencer(Node):
    """The sequencer node; see the module docstring."""

    def __init__(self, **kwargs):
        super().__init__('grasp_sequencer', **kwargs)
        p = declare(self, SPECS)
        from ..io.sequence_files import load_sequence

        self.sequence = load_sequence(p['sequence'], p['hold_s'] or None)
        self.joint_names = list(p['joint_names'])
        self.tol = math.radians(p['settle_tolerance_deg'])
        self.wait_s = p['wait_for_controller_s']
        self.stall_s = p['stalled_clock_timeout_s']
        self._last_now, self._stalled = None, 0.0
        n = len(self.sequence.motions_rad)
        self.targets = np.array(self.sequence.motions_rad)
        self.ends = np.cumsum(self.sequence.holds_s)
        self.starts = self.ends - np.array(self.sequence.holds_s)
        self.reached: List[Optional[np.ndarray]] = [None] * n
        self.reached_stamp: List[Optional[float]] = [None] * n
        self.first_stamp: List[Optional[float]] = [None] * n
        self.last_unsettled: List[Optional[float]] = [None] * n
        self.t0: Optional[float] = None
        self.k = -1
        self.done = False
        self.exit_code = 0
        self._plant_stamp: Optional[float] = None  # latest /joint_states stamp
        self._waited = 0.0
        self._since_publish = 0.0
        self._log = Throttle(1.0)
        #: when the plant released the object, s since t0 (None: held)
        self.released_at: Optional[float] = None

        self._pub = self.create_publisher(
            Float64MultiArray, '/pid_controller/reference', REFERENCE_QOS
        )
        self.create_subscription(JointState, '/joint_states', self._on_joint_state, 10)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)
        self._tick_s = 0.002
        self.create_timer(self._tick_s, self._on_tick, clock=steady_clock())
        self.get_logger().info(
            f'grasp_sequencer: {n} motions from {self.sequence.source} '
            f'({self.sequence.duration_s:g} s); waiting for a controller on '
            f'/pid_controller/reference'
        )

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _start_time(self) -> float:
        """t0: now, and not before the plant's latest state (a /clock not received yet)."""
        if switch_to_sim_clock(self):
            return max(self._now(), self._plant_stamp)
        return self._now()

    def _on_joint_state(self, msg: JointState) -> None:
        if self.t0 is None:
            self._plant_stamp = m.time_to_seconds(msg.header.stamp)
            return
        try:
            q, _, _ = m.joint_state_to_arrays(msg, self.joint_names, require=('position',))
        except ValueError as exc:
            # not silently: a summary built without these states would look like a stall
            self._log(
                self.get_logger().warn,
                'bad-input',
                f'dropped a joint state (not counted in the summary): {exc}',
            )
            return
        t = m.time_to_seconds(msg.header.stamp) - self.t0
        # switch on the plant's own time, as soon as a state shows the motion's end (the
        # timer below would react only at its next wall-clock tick, late on a busy host)
        self._advance(t)
        k = int(np.searchsorted(self.ends, t, side='right'))
        if t < 0 or not 0 <= k < len(self.ends):
            return
        if self.first_stamp[k] is None:
            self.first_stamp[k] = t
        if self.reached_stamp[k] is None or t >= self.reached_stamp[k]:
            self.reached[k], self.reached_stamp[k] = q, t
        if np.max(np.abs(q - self.targets[k])) >= self.tol:
            self.last_unsettled[k] = t

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        if self.t0 is None or self.released_at is not None:
            return
        for status in msg.status:
            found = RELEASED_RE.search(status.message)
            if found:
                self.released_at = float(found.group(1)) - self.t0
                self.get_logger().warn(
                    f'{status.name}: {status.message}: the motions from '
                    f't = {self.released_at:.4f} s on run without the object'
                )
                return

    def _on_tick(self) -> None:
        if self.done:
            return
        if self.t0 is None:
            if self._pub.get_subscription_count() > 0 and self._plant_stamp is not None:
                self.t0 = self._start_time()
                self._start(0)
            else:
                self._waited += self._tick_s
                if self._waited > self.wait_s:
                    self.get_logger().error(
                        f'no controller subscribed to /pid_controller/reference'
                        f'{"" if self._plant_stamp is not None else " (and no /joint_states)"}'
                        f' within {self.wait_s} s: giving up'
                    )
                    self.exit_code, self.done = 1, True
            return
        self._since_publish += self._tick_s
        if self._since_publish >= REPUBLISH_S and 0 <= self.k < len(self.ends):
            self._since_publish = 0.0
            self._pub.publish(m.make_float64_multiarray(self.targets[self.k]))
        now = self._now()
        if now == self._last_now:
            self._stalled += self._tick_s
            if self._stalled > self.stall_s:
                self.get_logger().error(
                    f'the clock has stood still at t = {now:.4f} s for {self.stall_s} s during '
                    f'motion {self.k + 1}: giving up (is the simulator running?)'
                )
                self.exit_code, self.done = 1, True
                return
        else:
            self._last_now, self._stalled = now, 0.0
        self._advance(now - self.t0)

    def _advance(self, t: float) -> None:
        """Start every motion whose predecessor has ended by ``t`` (s since t0)."""
        while not self.done and self.k < len(self.ends) and t >= self.ends[self.k]:
            if self.k + 1 < len(self.ends):
                self._start(self.k + 1)
            else:
                self._finish()

    def _start(self, k: int) -> None:
        self.k = k
        ref = self.targets[k]
        self._pub.publish(m.make_float64_multiarray(ref))
        self._since_publish = 0.0
        d = np.degrees(ref)
        print(
            f'motion {k + 1}/{len(self.ends)} start t={self.t0 + self.starts[k]:.6f} s '
            f'reference_deg {d[0]:.6f} {d[1]:.6f}',
            flush=True,
        )

    def _finish(self) -> None:
        self.k = len(self.ends)
        n = len(self.ends)
        print(f'sequence {self.sequence.name!r} done: {n} motions', flush=True)
        for k in range(n):
            des = np.degrees(self.targets[k])
            if self.reached[k] is None:
                print(
                    f'summary motion {k + 1}/{n} desired_deg {des[0]:.3f} {des[1]:.3f} '
                    f'reached_deg nan nan error_deg nan nan settle_s nan',
                    flush=True,
                )
                continue
            got = np.degrees(self.reached[k])
            if self.last_unsettled[k] is None:
                settle = 0.0
            elif self.last_unsettled[k] >= self.reached_stamp[k]:
                settle = math.nan
            else:
                settle = self.last_unsettled[k] - self.starts[k]
            dropped = (
                f' object_released_at_s {self.released_at:.4f}'
                if self.released_at is not None and self.ends[k] > self.released_at
                else ''
            )
            print(
                f'summary motion {k + 1}/{n} desired_deg {des[0]:.3f} {des[1]:.3f} '
                f'reached_deg {got[0]:.3f} {got[1]:.3f} '
                f'error_deg {got[0] - des[0]:.3f} {got[1] - des[1]:.3f} '
                f'settle_s {settle:.3f}{dropped}',
                flush=True,
            )
        self.done = True


def main(args=None) -> int:
    """Console script ``grasp_sequencer``."""
    return run(GraspSequencer, args=args)


if __name__ == '__main__':
    raise SystemExit(main())
