"""``cia402_driver``: the real hardware side of the contract, for CiA 402 (CANopen) servo drives.

The same topics as ``gripper_sim`` and ``dc_motor_driver`` on the hardware
side — ``/joint_states`` (rad, rad/s, and the drives' torque actual 0x6077 in
N·m as effort), torques in on ``/effort_controller/commands`` (or by name on
``/joint_commands``), ``/diagnostics``, ``~/reset`` — so the PID, the
predictor and the sequencer run unchanged on real fingers. The drives are
described by a parameter file (``drive_config``, see ``config/drives/``);
the protocol is :mod:`soft_gripper.drives.canopen_master` on ``canopen`` and
``python-can``.

Pacing is the wall clock (a real motor does not wait): a steady timer at
``state_rate_hz`` sends each drive its target torque (RPDO) and one SYNC
(``bus.sync: producer``), and publishes the positions and velocities the
drives answered with at the previous SYNC. With ``bus.sync: external`` the
RPDOs go out when the other producer's SYNC arrives.

Safety (latched until ``~/reset``): a torque stream older than
``torque_timeout_s``, a drive fault or EMCY message, a lost heartbeat, a
drive that stops answering SYNC or whose answers trail the SYNCs (stale
positions), a joint outside its travel
(``min/max_position_deg`` of the file) or a stopped external SYNC → zero
torque, quick stop, disable voltage on every drive; ``/diagnostics`` at level
ERROR names the joint, node, cause and the drive's error code with its text;
``~/reset`` does fault reset and the enable sequence again. On Ctrl-C the
drives are quick-stopped and disabled (confirmed by reading their statusword)
before the process exits.
"""

from __future__ import annotations

import time
from typing import Optional

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from ..drives import cia402 as c
from ..drives.canopen_master import Cia402Master, DriveError, Fault
from ..drives.host import change_priority
from . import messages as m
from .hardware_node import COMMAND_QOS, JOINT_STATES_QOS
from .node_support import (
    DEFAULT_JOINT_NAMES,
    ParamSpec,
    Throttle,
    declare,
    jitter_us,
    run,
    steady_clock,
)

#: The wall-clock pacing of HardwareNode, the only one a drive can follow.
WALL_CLOCK_PACING = 'free_run'

SPECS = (
    ParamSpec(
        'joint_names',
        list(DEFAULT_JOINT_NAMES),
        'Joint names, right finger first (each must be in the drive file)',
        read_only=True,
    ),
    ParamSpec(
        'drive_config',
        'epos4',
        'Drive parameter file: a path, or a name in config/drives/',
        read_only=True,
    ),
    ParamSpec(
        'can_interface',
        '',
        "python-can interface, overrides the file's bus.interface ('' = as in the file)",
        read_only=True,
    ),
    ParamSpec(
        'can_channel',
        '',
        "CAN channel, overrides bus.channel ('' = as in the file)",
        read_only=True,
    ),
    ParamSpec(
        'pacing',
        WALL_CLOCK_PACING,
        f"'{WALL_CLOCK_PACING}' only: a drive runs on the wall clock",
        read_only=True,
        additional=f'one of: {WALL_CLOCK_PACING}',
    ),
    ParamSpec(
        'state_rate_hz',
        200.0,
        'Loop = SYNC rate, Hz (200: what the Python PID over DDS keeps up with; '
        'docs/real_gripper.md)',
        1.0,
        10000.0,
        read_only=True,
    ),
    ParamSpec(
        'torque_timeout_s',
        0.1,
        'No valid torque command for this long (wall) stops the drives, s',
        1e-3,
        3600.0,
        read_only=True,
    ),
    ParamSpec(
        'diagnostics_period_s', 1.0, 'Period of /diagnostics, s', 0.01, 3600.0, read_only=True
    ),
    ParamSpec(
        'nice',
        0,
        'Change of this process\'s nice value at start (negative = higher priority, where '
        'the host permits it): a starved loop reads the drives\' answers late and stops on lag',
        -20,
        19,
        read_only=True,
    ),
)


class Cia402Driver(Node):
    """The CiA 402 driver node; see the module docstring."""

    def __init__(self, **kwargs):
        super().__init__('cia402_driver', **kwargs)
        p = declare(self, SPECS)
        if p['pacing'] != WALL_CLOCK_PACING:
            raise ValueError(
                f"pacing = {p['pacing']!r}: cia402_driver runs on the wall clock "
                f"(pacing '{WALL_CLOCK_PACING}'); drives cannot be lockstepped"
            )
        self.joint_names = list(p['joint_names'])
        self.n = len(self.joint_names)
        self.period_s = 1.0 / p['state_rate_hz']
        self.torque_timeout_s = p['torque_timeout_s']
        cfg = c.load_drive_config(p['drive_config'], self.joint_names)
        bus = cfg.bus
        overrides = {
            k: v for k, v in (('interface', p['can_interface']), ('channel', p['can_channel'])) if v
        }
        if overrides:
            import dataclasses

            cfg = dataclasses.replace(cfg, bus=dataclasses.replace(bus, **overrides))
        self.cfg = cfg
        self._log = Throttle(1.0)
        if p['nice']:
            self.get_logger().info(change_priority(p['nice']))
        self.master = Cia402Master(
            cfg, self.period_s, log=self.get_logger().info, warn=self.get_logger().warn
        )
        try:
            self.master.start()
        except Exception:
            self.master.shutdown()  # leave no drive half-configured and enabled
            raise
        self.modes = [c.MODE_NAMES[ax.mode] for ax in self.master.axes]

        self._cmd: Optional[np.ndarray] = None
        self._cmd_wall: Optional[float] = None
        self.dropped_commands = 0
        self.stops = 0
        self._also = []
        self._last_tick: Optional[float] = None
        self._intervals, self._busy = [], []
        self._overruns_total = 0
        self._win_start = time.monotonic()

        self._js_pub = self.create_publisher(JointState, '/joint_states', JOINT_STATES_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(
            Float64MultiArray, '/effort_controller/commands', self._on_command, COMMAND_QOS
        )
        self.create_subscription(JointState, '/joint_commands', self._on_joint_command, COMMAND_QOS)
        self.create_service(Trigger, '~/reset', self._on_reset)
        wall = steady_clock()
        self.create_timer(self.period_s, self._on_tick, clock=wall)
        self.create_timer(p['diagnostics_period_s'], self._on_diagnostics, clock=wall)
        self.get_logger().info(
            f'cia402_driver: {len(self.master.axes)} drives on {bus.interface}:'
            f'{cfg.bus.channel} ({cfg.source}), modes {self.modes}, SYNC {bus.sync} at '
            f'{1.0 / self.period_s:g} Hz; joints {self.joint_names}; operation enabled'
        )

    # ------------------------------------------------------------ input
    def _accept(self, u: np.ndarray, source: str) -> None:
        over = [
            f'{name} {v:g} N·m'
            for name, v, j in zip(self.joint_names, u, self.cfg.joints)
            if abs(v) > j.max_joint_torque_nm
        ]
        if over:
            self._log(
                self.get_logger().warn,
                'clamp:' + source,
                f'{source}: {", ".join(over)} beyond max_joint_torque_nm of '
                f'{self.cfg.source}: saturated at the limit',
            )
        self._cmd, self._cmd_wall = u, time.monotonic()

    def _drop(self, source: str, reason: str) -> None:
        self.dropped_commands += 1
        self._log(
            self.get_logger().warn,
            'drop:' + source,
            f'dropped a command on {source}: {reason}; keeping the last valid torques',
        )

    def _on_command(self, msg: Float64MultiArray) -> None:
        self._take(
            '/effort_controller/commands',
            lambda: m.float64_array(msg, self.n, '/effort_controller/commands'),
        )

    def _on_joint_command(self, msg: JointState) -> None:
        self._take('/joint_commands', lambda: m.joint_command_efforts(msg, self.joint_names))

    def _take(self, source: str, convert) -> None:
        try:
            u = convert()
        except ValueError as exc:
            self._drop(source, str(exc))
            return
        self._accept(u, source)

    # ------------------------------------------------------------ loop
    def _on_tick(self) -> None:
        now = time.monotonic()
        if self._last_tick is not None:
            self._intervals.append(now - self._last_tick)
        self._last_tick = now
        if self.master.fault is None:
            fault = self.master.check(now)
            if (
                fault is None
                and self._cmd_wall is not None
                and now - self._cmd_wall > self.torque_timeout_s
            ):
                fault = Fault(
                    'controller',
                    0,
                    'torque_timeout',
                    f'no valid torque command for {now - self._cmd_wall:.3f} s '
                    f'(torque_timeout_s = {self.torque_timeout_s} s)',
                )
            if fault is not None:
                self._stop(fault)
        else:
            for also in self.master.new_emcys():  # what else the drives report meanwhile
                self._also.append(also.describe())
                self.get_logger().error(f'also: {also.describe()}')
        torque = (
            self._cmd if (self._cmd is not None and self.master.fault is None) else np.zeros(self.n)
        )
        self.master.cycle(torque)
        self.master.wait_for_answers(0.4 * self.period_s)
        self._js_pub.publish(
            m.arrays_to_joint_state(
                self.get_clock().now(),
                self.joint_names,
                self.master.positions(),
                self.master.velocities(),
                self.master.torques(),
            )
        )
        self._busy.append(time.monotonic() - now)

    def _stop(self, fault: Fault) -> None:
        self.stops += 1
        self.master.stop(fault)
        self.get_logger().error(
            f'drives stopped: {fault.describe()}; zero torque, quick stop and disable voltage '
            f'sent to every drive; call ~/reset to re-enable'
        )

    # ------------------------------------------------------------ reset, diagnostics
    def _on_reset(self, request, response):
        self._cmd, self._cmd_wall = None, None
        was = self.master.fault
        self._also = []
        try:
            self.master.reset()
        except DriveError as exc:
            response.success, response.message = False, f'not re-enabled: {exc}'
            self.get_logger().error(response.message)
            return response
        response.success = True
        response.message = (
            'drives re-enabled'
            + (f' after: {was.describe()}' if was else '')
            + '; zero torque until the next command'
        )
        self.get_logger().info(response.message)
        return response

    def loop_statistics(self, now: float) -> dict:
        iv = np.asarray(self._intervals) if self._intervals else np.full(1, self.period_s)
        busy = np.asarray(self._busy) if self._busy else np.zeros(1)
        overruns = int(
            np.count_nonzero(iv > 1.5 * self.period_s) + np.count_nonzero(busy > self.period_s)
        )
        self._overruns_total += overruns
        window = max(now - self._win_start, 1e-9)
        f = self.master.fault
        stats = {
            'cycles_per_s': len(self._busy) / window,
            'rate_hz': 1.0 / self.period_s,
            'overruns_window': overruns,
            'overruns_total': self._overruns_total,
            **jitter_us(iv, self.period_s),
            'tick_mean_us': float(busy.mean() * 1e6),
            'tick_max_us': float(busy.max() * 1e6),
            'dropped_commands_total': self.dropped_commands,
            'stops_total': self.stops,
            'sync': self.cfg.bus.sync,
            'fault': f.describe() if f else '',
            'error_code': f'0x{f.error_code:04X}' if f else '0x0000',
            'error_text': c.emcy_text(f.error_code) if f and f.error_code else '',
        }
        for ax, state, mode in zip(self.master.axes, self.master.states(), self.modes):
            stats[f'{ax.cfg.joint}.node_id'] = ax.cfg.node_id
            stats[f'{ax.cfg.joint}.state'] = state
            stats[f'{ax.cfg.joint}.mode'] = mode
        return stats

    def _on_diagnostics(self) -> None:
        now = time.monotonic()
        s = self.loop_statistics(now)
        f = self.master.fault
        if f is not None:
            also = ''.join(f'; also: {a}' for a in self._also)
            level, text = 2, f'drives stopped: {f.describe()}{also}; ~/reset to re-enable'
        elif s['overruns_window']:
            level, text = 1, f"{s['overruns_window']} overrun(s)"
        else:
            level, text = 0, 'operation enabled'
        self._diag_pub.publish(
            m.diagnostic_array(
                self.get_clock().now(),
                f'{self.get_name()}: drives',
                self.get_name(),
                level,
                text,
                s,
            )
        )
        self._intervals, self._busy = [], []
        self._win_start = now

    def destroy_node(self):
        """Ctrl-C / shutdown: zero torque, quick stop, disable, confirm — then go."""
        master = getattr(self, 'master', None)
        if master is not None:
            self.master = None
            for line in master.shutdown():
                print(f'[cia402_driver] {line}', flush=True)
        return super().destroy_node()


def main(args=None) -> int:
    """Console script ``cia402_driver``."""
    return run(Cia402Driver, args=args)


if __name__ == '__main__':
    raise SystemExit(main())
