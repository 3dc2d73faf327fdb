"""The CANopen master side of ``cia402_driver``, on ``canopen`` over ``python-can`` (no rclpy).

:class:`Cia402Master` owns one :class:`canopen.Network` and one
:class:`canopen.RemoteNode` per joint, and does, per drive:

1. check: the device answers SDO, its device type (0x1000) is a CiA 402
   drive, its motor rated torque (0x6076) agrees with the parameter file
   (the torque scale depends on it);
2. configure (NMT pre-operational, SDO): target torque 0 (0x6071), max
   torque (0x6072), SYNC period (0x1006), heartbeat (0x1017), the PDOs —
   RPDO1 = controlword 0x6040 + target torque 0x6071, TPDO1 = statusword
   0x6041 + position actual 0x6064 + torque actual 0x6077, TPDO2 = velocity
   actual 0x606C + error code 0x603F, all synchronous (transmission type 1),
   the other PDOs disabled — and the mode (0x6060: cyclic synchronous torque
   where 0x6502 lists it, else profile torque), read back from 0x6061;
3. NMT operational, then the power state machine over SDO: fault reset →
   shutdown → switch on → enable operation (:func:`cia402.enable_step`).

Then :meth:`Cia402Master.cycle` once per period: RPDO1 of every drive, then
one SYNC (``bus.sync: producer``; with ``external`` the RPDOs are sent when
the other producer's SYNC arrives). The drives apply the torque at that SYNC
and answer with their TPDOs, read asynchronously by ``canopen``'s notifier.

Safety: :meth:`Cia402Master.check` finds what must stop the drives — an EMCY,
a drive in *Fault* or out of *Operation enabled*, a heartbeat older than
``heartbeat_timeout_s``, TPDOs stopped or trailing the SYNCs by more than
:attr:`Cia402Master.max_lag` periods for as long, a position outside the joint's
travel, an external SYNC that stopped — and :meth:`Cia402Master.stop`
latches it: every drive gets target torque 0 with *quick stop*, then
*disable voltage*, until :meth:`Cia402Master.reset` (fault reset and the
enable sequence again).

``canopen`` logs its own view of failures (``Transfer aborted by client with
code 0x05040000`` after an SDO timeout, which Python's last-resort handler
prints raw to stderr). :class:`LibraryLog` keeps those records from the user:
every SDO failure reaches the master as an exception and is reported as a
:class:`DriveError` or a warning naming joint, node and what was being done;
any other record of the library becomes a warning saying which part of the
CAN stack reported it and when.
"""

from __future__ import annotations

import errno
import logging
import math
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable, List, Optional, Sequence

import canopen
from canopen import objectdictionary as od
from canopen.sdo import SdoAbortedError, SdoCommunicationError

from . import cia402 as c

_SYNC_COB_ID = 0x80
_PDO_DISABLED = 1 << 31

#: (index, name, data type, access, PDO-mappable, default) of the single objects used
_VARIABLES = (
    (c.OBJ_DEVICE_TYPE, 'Device type', od.UNSIGNED32, 'ro', False, 0),
    (c.OBJ_ERROR_REGISTER, 'Error register', od.UNSIGNED8, 'ro', True, 0),
    (c.OBJ_COB_ID_SYNC, 'COB-ID SYNC', od.UNSIGNED32, 'rw', False, _SYNC_COB_ID),
    (c.OBJ_COMM_CYCLE_PERIOD, 'Communication cycle period', od.UNSIGNED32, 'rw', False, 0),
    (c.OBJ_HEARTBEAT_PRODUCER, 'Producer heartbeat time', od.UNSIGNED16, 'rw', False, 0),
    (c.OBJ_ERROR_CODE, 'Error code', od.UNSIGNED16, 'ro', True, 0),
    (c.OBJ_CONTROLWORD, 'Controlword', od.UNSIGNED16, 'rw', True, 0),
    (c.OBJ_STATUSWORD, 'Statusword', od.UNSIGNED16, 'ro', True, 0),
    (c.OBJ_QUICK_STOP_OPTION, 'Quick stop option code', od.INTEGER16, 'rw', False, 2),
    (c.OBJ_MODES_OF_OPERATION, 'Modes of operation', od.INTEGER8, 'rw', True, 0),
    (c.OBJ_MODES_DISPLAY, 'Modes of operation display', od.INTEGER8, 'ro', True, 0),
    (c.OBJ_POSITION_ACTUAL, 'Position actual value', od.INTEGER32, 'ro', True, 0),
    (c.OBJ_VELOCITY_ACTUAL, 'Velocity actual value', od.INTEGER32, 'ro', True, 0),
    (c.OBJ_TARGET_TORQUE, 'Target torque', od.INTEGER16, 'rw', True, 0),
    (c.OBJ_MAX_TORQUE, 'Max torque', od.UNSIGNED16, 'rw', True, c.INT16_MAX),
    (c.OBJ_MOTOR_RATED_TORQUE, 'Motor rated torque', od.UNSIGNED32, 'rw', False, 0),
    (c.OBJ_TORQUE_ACTUAL, 'Torque actual value', od.INTEGER16, 'ro', True, 0),
    (c.OBJ_SUPPORTED_MODES, 'Supported drive modes', od.UNSIGNED32, 'ro', False, 0),
)
N_PDOS = 4


def _var(name, index, sub, dtype, access, default, mappable=False):
    v = od.ODVariable(name, index, sub)
    v.data_type, v.access_type, v.default, v.pdo_mappable = dtype, access, default, mappable
    return v


def cia402_object_dictionary(node_id: int) -> od.ObjectDictionary:
    """The CiA 301/402 objects :class:`Cia402Master` uses, for node ``node_id``.

    Every object is standard, so this serves any CiA 402 drive; a vendor EDS
    describes the same objects (and more).
    """
    d = od.ObjectDictionary()
    d.node_id = node_id
    for index, name, dtype, access, mappable, default in _VARIABLES:
        d.add_object(_var(name, index, 0, dtype, access, default, mappable))
    for n in range(N_PDOS):
        for com, mp, base, label in (
            (c.OBJ_RPDO_COMM, c.OBJ_RPDO_MAP, 0x200, 'RPDO'),
            (c.OBJ_TPDO_COMM, c.OBJ_TPDO_MAP, 0x180, 'TPDO'),
        ):
            rec = od.ODRecord(f'{label}{n + 1} communication parameter', com + n)
            rec.add_member(_var('Highest sub-index', com + n, 0, od.UNSIGNED8, 'ro', 5))
            rec.add_member(
                _var('COB-ID', com + n, 1, od.UNSIGNED32, 'rw', base + 0x100 * n + node_id)
            )
            rec.add_member(_var('Transmission type', com + n, 2, od.UNSIGNED8, 'rw', 255))
            rec.add_member(_var('Inhibit time', com + n, 3, od.UNSIGNED16, 'rw', 0))
            rec.add_member(_var('Event timer', com + n, 5, od.UNSIGNED16, 'rw', 0))
            d.add_object(rec)
            mrec = od.ODRecord(f'{label}{n + 1} mapping parameter', mp + n)
            mrec.add_member(_var('Number of mapped objects', mp + n, 0, od.UNSIGNED8, 'rw', 0))
            for k in range(1, 9):
                mrec.add_member(_var(f'Mapped object {k}', mp + n, k, od.UNSIGNED32, 'rw', 0))
            d.add_object(mrec)
    return d


class LibraryLog(logging.Handler):
    """Takes the records of the ``canopen`` logger so that none reaches the user raw.

    Installed once per process on the ``canopen`` logger (which then stops
    propagating to the root logger); each :class:`Cia402Master` adds its
    warning sink while open. Records of the SDO client are dropped: its
    failures are raised to the master as well, which names the drive and the
    access (:meth:`Cia402Master._sdo`). Other records at WARNING or above go to
    the sinks as one line naming the library module and the wall time.
    """

    #: loggers whose failures the master also receives as exceptions
    RAISED_TOO = ('canopen.sdo.client',)

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.sinks: List[Callable[[str], None]] = []
        self.dropped = 0

    @classmethod
    def install(cls) -> 'LibraryLog':
        lib = logging.getLogger('canopen')
        for h in lib.handlers:
            if isinstance(h, cls):
                return h
        h = cls()
        lib.addHandler(h)
        lib.propagate = False
        return h

    def emit(self, record: logging.LogRecord) -> None:
        if record.name.startswith(self.RAISED_TOO):
            self.dropped += 1
            return
        try:
            what = record.getMessage()
        except Exception:  # a malformed record: still say where it came from
            what = str(record.msg)
        when = time.strftime('%H:%M:%S', time.localtime(record.created))
        line = (
            f'CAN stack ({record.name}, {record.levelname.lower()} at {when}'
            f'.{int(record.msecs):03d}): {what}'
        )
        for sink in list(self.sinks) or [lambda t: print(t, file=sys.stderr, flush=True)]:
            sink(line)


class DriveError(RuntimeError):
    """A drive refused, faulted or cannot be reached; the message says which and what to do."""


@dataclass
class Fault:
    """What stopped the drives."""

    joint: str
    node_id: int
    kind: str  # emcy, fault, state, heartbeat, tpdo, position_limit, sync, ...
    text: str
    error_code: int = 0

    def describe(self) -> str:
        code = (
            f'; error code 0x{self.error_code:04X} ({c.emcy_text(self.error_code)})'
            if self.error_code
            else ''
        )
        return f'{self.joint} (node {self.node_id}): {self.kind}: {self.text}{code}'


@dataclass
class _Axis:
    cfg: c.JointDrive
    node: canopen.RemoteNode
    mode: int = 0
    rpdo: Any = None  # canopen PdoMap / PdoVariable, set by _map_pdos
    cw_var: Any = None
    torque_var: Any = None
    tpdo1: Any = None
    tpdo2: Any = None
    emcys: List = field(default_factory=list)
    last_hb: Optional[float] = None
    answers: int = 0  # TPDO1 received since the drives were (re-)enabled
    lag_since: Optional[float] = None  # monotonic time the answers began to trail > max_lag


def _interrupted_drain(exc: BaseException) -> bool:
    """Whether ``exc`` (from a bus's send) is a serial drain cut short by a signal."""
    try:
        import termios
    except ImportError:  # not a POSIX serial port
        return False
    cause = exc.__cause__
    return isinstance(cause, termios.error) and bool(cause.args) and cause.args[0] == errno.EINTR


def tolerate_interrupted_drain(bus) -> None:
    """Make ``bus.send`` treat a signal during the serial drain as a sent frame.

    A serial adapter (SLCAN) writes the frame, then waits for the port to drain
    (``tcdrain``). The kernel returns EINTR from that wait whenever a signal is pending,
    even with SA_RESTART, so the Ctrl-C that stops the driver would fail the cycle that
    is sending and skip the drives' orderly disable. The frame is in the port's buffer by
    then: re-sending it would duplicate a SYNC, so the send counts as done. Any other
    error is raised as before.
    """
    send = bus.send

    def send_tolerating_eintr(msg, timeout=None):
        try:
            return send(msg, timeout)
        except Exception as exc:
            if _interrupted_drain(exc):
                return None
            raise

    bus.send = send_tolerating_eintr


def _interface_options(interface: str) -> dict:
    """Keyword arguments of ``can.Bus`` beyond interface, channel and bit rate.

    python-can's slcan reader asks the serial port for one byte at a time with the port's
    timeout, 1 ms by default: with nothing on the line it polls the port a thousand times
    a second, which took most of this process's CPU on a small host. A read returns as soon
    as a byte arrives, so a longer port timeout adds no latency; it only ends the polling.
    """
    return {'timeout': 0.05} if interface == 'slcan' else {}


class Cia402Master:
    """Several CiA 402 drives on one bus; see the module docstring.

    Parameters
    ----------
    config : cia402.DriveConfig
    period_s : float
        Loop (SYNC) period, s.
    bus : can.BusABC, optional
        An open python-can bus (tests); by default one is opened from
        ``config.bus``.
    log : callable(str), optional
        Where progress lines go.
    warn : callable(str), optional
        Where warnings go (what the CAN library reports, a quick stop a drive did not
        acknowledge); default ``log``.
    """

    def __init__(
        self,
        config: c.DriveConfig,
        period_s: float,
        bus=None,
        log: Callable[[str], None] = print,
        warn: Optional[Callable[[str], None]] = None,
    ) -> None:
        self.config, self.period_s, self.log = config, float(period_s), log
        self.warn = warn or log
        self._library_log = LibraryLog.install()
        self._library_log.sinks.append(self.warn)
        self.network = canopen.Network(bus)
        self._lock = threading.Lock()
        self._answered = threading.Condition()
        self.axes: List[_Axis] = []
        self.fault: Optional[Fault] = None
        self._stop_cycles = 0
        self.enabled = False
        self._closed = False
        self._reported: set = set()
        self._sync_wall = 0.0
        self._enabled_wall = 0.0
        self._syncs_at_enable = 0
        #: TPDO answers may trail the SYNCs by at most this many, for at most this many
        #: periods (a bus, an adapter or a host that cannot keep up delivers ever older
        #: positions: stop, do not steer on them; a backlog that drains within that time
        #: is a stall that ended — the answers of the SYNCs sent meanwhile arrive together);
        #: ``bus.max_lag_s`` of the drive file, at least 10 periods
        self.max_lag = max(10, int(math.ceil(config.bus.max_lag_s / self.period_s - 1e-9)))
        self.cycles = 0
        self.syncs_seen = 0
        self._last_sync: Optional[float] = None
        self._torque_pm = [0] * len(config.joints)
        b = config.bus
        try:
            if bus is None:
                self.network.connect(
                    interface=b.interface,
                    channel=b.channel,
                    bitrate=b.bitrate,
                    **_interface_options(b.interface),
                )
            else:
                self.network.connect()
        except Exception as exc:
            raise DriveError(
                f'cannot open the CAN bus {b.interface}:{b.channel} at {b.bitrate} '
                f'bit/s: {exc}; is the adapter plugged in and up (socketcan: '
                f'ip link set {b.channel} up type can bitrate {b.bitrate})? '
                f'Another adapter: set bus.interface/bus.channel in '
                f'{config.source} or the can_interface/can_channel '
                f'parameters'
            ) from None
        tolerate_interrupted_drain(self.network.bus)
        for j in config.joints:
            node = canopen.RemoteNode(j.node_id, cia402_object_dictionary(j.node_id))
            self.network.add_node(node)
            ax = _Axis(cfg=j, node=node)
            node.emcy.add_callback(lambda e, ax=ax: self._on_emcy(ax, e))
            node.nmt.add_heartbeat_callback(lambda st, ax=ax: self._on_heartbeat(ax))
            self.axes.append(ax)
        if b.sync == 'external':
            self.network.subscribe(_SYNC_COB_ID, self._on_external_sync)

    # ------------------------------------------------------------ callbacks (notifier thread)
    def _on_emcy(self, ax: _Axis, err) -> None:
        ax.emcys.append(err)

    def _on_answer(self, ax: _Axis) -> None:
        with self._answered:
            ax.answers += 1
            self._answered.notify_all()

    def _on_second_answer(self) -> None:
        with self._answered:
            self._answered.notify_all()

    def _on_heartbeat(self, ax: _Axis) -> None:
        ax.last_hb = time.monotonic()

    def _on_external_sync(self, can_id, data, timestamp) -> None:
        self.syncs_seen += 1
        self._last_sync = time.monotonic()
        with self._lock:
            self._send_rpdos()

    # ------------------------------------------------------------ SDO helpers
    def _sdo(self, ax: _Axis, what: str, fn):
        try:
            return fn()
        except SdoCommunicationError:
            raise DriveError(
                f'{ax.cfg.joint} (node {ax.cfg.node_id}): no SDO answer while {what} '
                f'(waited {ax.node.sdo.RESPONSE_TIMEOUT:g} s); check power, wiring and '
                f'termination, the node id and the bitrate ({self.config.bus.bitrate} '
                f'bit/s)'
            ) from None
        except SdoAbortedError as exc:
            raise DriveError(
                f'{ax.cfg.joint} (node {ax.cfg.node_id}): the drive refused {what}: {exc}'
            ) from None

    def _read(self, ax, index, what=None):
        return self._sdo(ax, what or f'reading 0x{index:04X}', lambda: ax.node.sdo[index].raw)

    def _write(self, ax, index, value, what=None, optional=False):
        def go():
            ax.node.sdo[index].raw = value

        if optional:
            try:
                go()
            except (SdoAbortedError, SdoCommunicationError):
                return False
            return True
        self._sdo(ax, what or f'writing 0x{index:04X} = {value}', go)
        return True

    # ------------------------------------------------------------ start-up
    def start(self) -> None:
        """Check and configure every drive, NMT start, enable (fault reset allowed)."""
        for ax in self.axes:
            self._check_identity(ax)
            self._configure(ax)
        for ax in self.axes:
            ax.node.nmt.state = 'OPERATIONAL'
        self._enable_all(allow_fault_reset=True)

    def _check_identity(self, ax: _Axis) -> None:
        j = ax.cfg
        ax.node.nmt.state = 'PRE-OPERATIONAL'
        dev = self._read(ax, c.OBJ_DEVICE_TYPE, 'reading the device type 0x1000')
        if dev & 0xFFFF != 402:
            raise DriveError(
                f'{j.joint} (node {j.node_id}): device type 0x1000 = 0x{dev:08X}: '
                f'not a CiA 402 drive (low 16 bits must be 402)'
            )
        rated_mnm = self._read(ax, c.OBJ_MOTOR_RATED_TORQUE)
        want = j.rated_torque_nm * 1000.0
        if abs(rated_mnm - want) > 0.01 * want:
            raise DriveError(
                f'{j.joint} (node {j.node_id}): the drive\'s motor rated torque 0x6076 is '
                f'{rated_mnm} mN·m, the parameter file says rated_torque_nm = '
                f'{j.rated_torque_nm} N·m: target torques are in thousandths of 0x6076, so '
                f'the torque scale would be wrong; set one to the other'
            )
        bits = self._read(ax, c.OBJ_SUPPORTED_MODES)
        mode = c.choose_torque_mode(bits)
        if mode is None:
            raise DriveError(
                f'{j.joint} (node {j.node_id}): supported drive modes 0x6502 = '
                f'0x{bits:08X} lists neither cyclic synchronous torque (bit 9) nor '
                f'profile torque (bit 3)'
            )
        ax.mode = mode

    def _configure(self, ax: _Axis) -> None:
        j, b = ax.cfg, self.config.bus
        self._write(ax, c.OBJ_TARGET_TORQUE, 0)
        self._write(ax, c.OBJ_MAX_TORQUE, j.max_torque_permille)
        if b.sync == 'producer':
            self._write(ax, c.OBJ_COMM_CYCLE_PERIOD, int(round(self.period_s * 1e6)), optional=True)
        self._write(ax, c.OBJ_HEARTBEAT_PRODUCER, b.heartbeat_period_ms)
        self._sdo(ax, 'configuring the PDOs', lambda: self._map_pdos(ax))
        self._write(ax, c.OBJ_MODES_OF_OPERATION, ax.mode)
        shown = self._read(ax, c.OBJ_MODES_DISPLAY)
        if shown != ax.mode:
            raise DriveError(
                f'{j.joint} (node {j.node_id}): modes of operation 0x6060 = '
                f'{ax.mode} written, but 0x6061 shows {shown}'
            )
        self.log(
            f'{j.joint} (node {j.node_id}): CiA 402 drive, mode {ax.mode} '
            f'({c.MODE_NAMES[ax.mode]}), rated torque {j.rated_torque_nm:g} N·m, '
            f'gear {j.gear_ratio:g}, {j.counts_per_rev} counts/rev, direction '
            f'{j.direction:+d}, heartbeat {b.heartbeat_period_ms} ms'
        )

    def _map_pdos(self, ax: _Axis) -> None:
        node, nid = ax.node, ax.cfg.node_id
        plan = (
            (node.rpdo, 1, 0x200, (c.OBJ_CONTROLWORD, c.OBJ_TARGET_TORQUE)),
            (node.tpdo, 1, 0x180, (c.OBJ_STATUSWORD, c.OBJ_POSITION_ACTUAL, c.OBJ_TORQUE_ACTUAL)),
            (node.tpdo, 2, 0x280, (c.OBJ_VELOCITY_ACTUAL, c.OBJ_ERROR_CODE)),
        )
        used = {(id(p), n) for p, n, _, _ in plan}
        for pdos in (node.rpdo, node.tpdo):
            for n in pdos.map:
                if (id(pdos), n) in used:
                    continue
                m = pdos.map[n]
                m.clear()
                m.cob_id = m.predefined_cob_id or (0x180 if pdos is node.tpdo else 0x200) + nid
                m.enabled = False
                try:
                    m.save()
                except SdoAbortedError:
                    pass  # a drive with fewer PDOs
        for pdos, n, base, objects in plan:
            m = pdos.map[n]
            m.clear()
            for index in objects:
                m.add_variable(index)
            m.cob_id = base + nid
            m.trans_type = 1  # synchronous, every SYNC
            m.enabled = True
            m.save()
        ax.rpdo = node.rpdo.map[1]
        ax.cw_var = ax.rpdo[c.OBJ_CONTROLWORD]
        ax.torque_var = ax.rpdo[c.OBJ_TARGET_TORQUE]
        ax.tpdo1, ax.tpdo2 = node.tpdo.map[1], node.tpdo.map[2]
        if not ax.tpdo1.callbacks:
            ax.tpdo1.add_callback(lambda _m, ax=ax: self._on_answer(ax))
        if not ax.tpdo2.callbacks:
            ax.tpdo2.add_callback(lambda _m: self._on_second_answer())

    def _enable_all(self, allow_fault_reset: bool) -> None:
        for ax in self.axes:
            self._enable(ax, allow_fault_reset)
        now = time.monotonic()
        for ax in self.axes:
            ax.emcys.clear()
            ax.last_hb = ax.last_hb or now
        with self._lock:
            self.fault = None
            self._stop_cycles = 0
            self._torque_pm = [0] * len(self.axes)
            self.enabled = True
            self._enabled_wall = time.time()
            self._syncs_at_enable = self._syncs_total()
            for ax in self.axes:
                ax.answers = 0
                ax.lag_since = None
            self._last_sync = None

    def _enable(self, ax: _Axis, allow_fault_reset: bool) -> None:
        """fault reset → shutdown → switch on → enable operation, over SDO, bounded."""
        j = ax.cfg
        deadline = time.monotonic() + self.config.bus.enable_timeout_s
        self._write(ax, c.OBJ_TARGET_TORQUE, 0)
        steps = []
        last_cw = None
        while True:
            sw = self._read(ax, c.OBJ_STATUSWORD)
            state = c.decode_statusword(sw)
            if state is c.State.OPERATION_ENABLED:
                self.log(
                    f'{j.joint} (node {j.node_id}): operation enabled '
                    f'({" → ".join(steps) or "already"})'
                )
                return
            cw = c.enable_step(state, allow_fault_reset)
            if time.monotonic() > deadline:
                code = self._read(ax, c.OBJ_ERROR_CODE)
                raise DriveError(
                    f'{j.joint} (node {j.node_id}): not enabled within '
                    f'{self.config.bus.enable_timeout_s} s: the drive stays in {state.value} '
                    f'(statusword 0x{sw:04X}) after controlword 0x{last_cw or 0:04X}'
                    + (f'; error code 0x{code:04X} ({c.emcy_text(code)})' if code else '')
                )
            if cw is not None:
                if cw == c.CW_FAULT_RESET:
                    self._write(ax, c.OBJ_CONTROLWORD, c.CW_DISABLE_VOLTAGE)  # rising edge
                self._write(ax, c.OBJ_CONTROLWORD, cw)
                if cw != last_cw:
                    steps.append(
                        {
                            c.CW_FAULT_RESET: 'fault reset',
                            c.CW_SHUTDOWN: 'shutdown',
                            c.CW_SWITCH_ON: 'switch on',
                            c.CW_ENABLE_OPERATION: 'enable operation',
                            c.CW_DISABLE_VOLTAGE: 'disable voltage',
                        }[cw]
                    )
                last_cw = cw
            time.sleep(0.002)

    # ------------------------------------------------------------ cyclic
    def _send_rpdos(self) -> None:
        """RPDO1 of every drive with the latched torque (or the stop commands)."""
        stopping = self.fault is not None or not self.enabled
        if stopping:
            cw = c.CW_QUICK_STOP if self._stop_cycles < 2 else c.CW_DISABLE_VOLTAGE
            self._stop_cycles += 1
        else:
            cw = c.CW_ENABLE_OPERATION
        for ax, t in zip(self.axes, self._torque_pm):
            if ax.rpdo is None:
                continue
            ax.cw_var.raw = cw
            ax.torque_var.raw = 0 if stopping else t
            ax.rpdo.transmit()

    def cycle(self, torques_nm: Sequence[float]) -> None:
        """Latch the joint torques (N·m) and, as SYNC producer, send RPDOs and one SYNC."""
        with self._lock:
            self._torque_pm = [ax.cfg.torque_to_permille(t) for ax, t in zip(self.axes, torques_nm)]
            if self.config.bus.sync == 'producer':
                self._send_rpdos()
                self._sync_wall = time.time()
                self.network.sync.transmit()
            self.cycles += 1

    def wait_for_answers(self, timeout_s: float) -> bool:
        """Wait (bounded) until every drive's TPDOs answered the last SYNC.

        Publishing the answer of *this* SYNC rather than of the previous one
        takes a period out of the control loop's delay.
        """
        t_sync = self._sync_wall

        def answered() -> bool:
            return all(
                ax.tpdo2 is not None
                and (ax.tpdo2.timestamp or 0.0) >= t_sync
                and (ax.tpdo1.timestamp or 0.0) >= t_sync
                for ax in self.axes
            )

        # woken by the notifier thread's TPDO callbacks: a polling loop here competed
        # with that thread for the interpreter lock and made the answers it waits for late
        with self._answered:
            return self._answered.wait_for(answered, timeout_s)

    def positions(self) -> List[float]:
        return [
            ax.cfg.counts_to_rad(ax.tpdo1[c.OBJ_POSITION_ACTUAL].raw) if ax.tpdo1 else 0.0
            for ax in self.axes
        ]

    def velocities(self) -> List[float]:
        return [
            ax.cfg.velocity_to_rad_s(ax.tpdo2[c.OBJ_VELOCITY_ACTUAL].raw) if ax.tpdo2 else 0.0
            for ax in self.axes
        ]

    def torques(self) -> List[float]:
        """Torque actual (0x6077) at the joint, N·m."""
        return [
            ax.cfg.permille_to_torque(ax.tpdo1[c.OBJ_TORQUE_ACTUAL].raw) if ax.tpdo1 else 0.0
            for ax in self.axes
        ]

    def states(self) -> List[str]:
        out = []
        for ax in self.axes:
            if ax.tpdo1 is None or not ax.tpdo1.is_received:
                out.append('unknown')
                continue
            try:
                out.append(c.decode_statusword(ax.tpdo1[c.OBJ_STATUSWORD].raw).value)
            except ValueError as exc:
                out.append(str(exc))
        return out

    def _syncs_total(self) -> int:
        return self.cycles if self.config.bus.sync == 'producer' else self.syncs_seen

    def lags(self) -> List[int]:
        """Per drive: SYNCs since enable not yet answered by a TPDO1."""
        sent = self._syncs_total() - self._syncs_at_enable
        return [sent - ax.answers for ax in self.axes]

    # ------------------------------------------------------------ safety
    def check(self, now: Optional[float] = None) -> Optional[Fault]:
        """The first reason to stop the drives, or ``None`` (does not latch it)."""
        now = time.monotonic() if now is None else now
        b = self.config.bus
        for ax in self.axes:
            j = ax.cfg
            for e in ax.emcys:
                if e.code:
                    return Fault(
                        j.joint,
                        j.node_id,
                        'emcy',
                        f'emergency message (error register 0x{e.register:02X})',
                        e.code,
                    )
            if ax.last_hb is not None and now - ax.last_hb > b.heartbeat_timeout_s:
                return Fault(
                    j.joint,
                    j.node_id,
                    'heartbeat',
                    f'no heartbeat for {now - ax.last_hb:.3f} s (heartbeat_timeout_s '
                    f'= {b.heartbeat_timeout_s} s): drive lost',
                )
            if (
                not self.enabled
                or ax.tpdo1 is None
                or not ax.tpdo1.is_received
                or (ax.tpdo1.timestamp or 0.0) < self._enabled_wall
            ):
                continue  # nothing received since the drives were (re-)enabled
            age = now - _monotonic_of(ax.tpdo1.timestamp)
            # later than the heartbeat timeout: a drive gone from the bus is reported as
            # such, a drive that still beats but ignores SYNC as this
            if age > max(1.5 * b.heartbeat_timeout_s, 20 * self.period_s):
                return Fault(
                    j.joint,
                    j.node_id,
                    'tpdo',
                    f'no TPDO for {age:.3f} s: the drive stopped answering SYNC',
                )
            lag = self._syncs_total() - self._syncs_at_enable - ax.answers
            # behind while answers keep coming (a drive gone silent is the heartbeat's
            # case), and for max_lag periods: a backlog that persists, not the burst of
            # answers after a stall of the drive's or this host's receiving side, which
            # drains within a few ms
            if lag <= self.max_lag or age >= 0.5 * self.max_lag * self.period_s:
                ax.lag_since = None
            elif ax.lag_since is None:
                ax.lag_since = now
            trailing = 0.0 if ax.lag_since is None else now - ax.lag_since
            if ax.lag_since is not None and trailing >= self.max_lag * self.period_s:
                return Fault(
                    j.joint,
                    j.node_id,
                    'lag',
                    f'its answers trail the SYNCs by {lag} periods (limit '
                    f'{self.max_lag}, bus.max_lag_s = {self.config.bus.max_lag_s:g} s) for '
                    f'{trailing:.3f} s: the positions are stale; the bus, the adapter or '
                    f'this host cannot keep up at {1.0 / self.period_s:g} Hz: lower '
                    f'state_rate_hz',
                )
            sw = ax.tpdo1[c.OBJ_STATUSWORD].raw
            state = c.decode_statusword(sw)
            if state in (c.State.FAULT, c.State.FAULT_REACTION_ACTIVE):
                code = ax.tpdo2[c.OBJ_ERROR_CODE].raw if ax.tpdo2.is_received else 0
                code = code or next((e.code for e in ax.emcys if e.code), 0)
                return Fault(
                    j.joint,
                    j.node_id,
                    'fault',
                    f'drive in {state.value} (statusword 0x{sw:04X})',
                    code,
                )
            if state is not c.State.OPERATION_ENABLED:
                return Fault(
                    j.joint,
                    j.node_id,
                    'state',
                    f'drive left Operation enabled: {state.value} (statusword 0x{sw:04X})',
                )
            q = j.counts_to_rad(ax.tpdo1[c.OBJ_POSITION_ACTUAL].raw)
            if not j.min_position_rad <= q <= j.max_position_rad:
                return Fault(
                    j.joint,
                    j.node_id,
                    'position_limit',
                    f'position {math.degrees(q):.2f}° outside the allowed travel '
                    f'[{math.degrees(j.min_position_rad):.2f}°, '
                    f'{math.degrees(j.max_position_rad):.2f}°]',
                )
        if b.sync == 'external' and self.enabled:
            ref = self._last_sync
            if ref is not None and now - ref > b.sync_timeout_periods * self.period_s:
                return Fault(
                    'bus',
                    0,
                    'sync',
                    f'no SYNC from the external producer for '
                    f'{now - ref:.3f} s ({b.sync_timeout_periods:g} periods)',
                )
        return None

    def new_emcys(self) -> List[Fault]:
        """EMCY messages not reported yet (while stopped: what else the drives said)."""
        out = []
        for ax in self.axes:
            for e in ax.emcys:
                key = (ax.cfg.node_id, e.code, e.timestamp)
                if e.code and key not in self._reported:
                    self._reported.add(key)
                    out.append(
                        Fault(
                            ax.cfg.joint,
                            ax.cfg.node_id,
                            'emcy',
                            f'emergency message (error register 0x{e.register:02X})',
                            e.code,
                        )
                    )
        return out

    def stop(self, fault: Fault) -> None:
        """Latch ``fault``: zero torque, quick stop, then disable voltage, until :meth:`reset`."""
        with self._lock:
            if self.fault is None:
                self.fault = fault
                self._stop_cycles = 0
                self._send_rpdos()
        if fault.kind == 'emcy':
            for ax in self.axes:
                for e in ax.emcys:
                    if ax.cfg.node_id == fault.node_id and e.code == fault.error_code:
                        self._reported.add((ax.cfg.node_id, e.code, e.timestamp))
                        break
        # a drive also takes the quick stop by SDO at once (the RPDO waits for a SYNC);
        # not a drive whose heartbeat is gone: it cannot answer, and waiting for the SDO
        # timeout would hold the loop (and the other drives' stop RPDOs) that long
        now = time.monotonic()
        for ax in self.axes:
            if self._heartbeat_age(ax, now) > self.config.bus.heartbeat_timeout_s:
                continue
            try:
                self._write(
                    ax,
                    c.OBJ_CONTROLWORD,
                    c.CW_QUICK_STOP,
                    f'sending quick stop (controlword 0x{c.CW_QUICK_STOP:04X})',
                )
            except DriveError as exc:
                self.warn(
                    f'{exc}; the quick stop and disable voltage also go out by RPDO at every SYNC'
                )

    def _heartbeat_age(self, ax: _Axis, now: float) -> float:
        """Seconds since the drive's last heartbeat (infinite if none was ever seen)."""
        return math.inf if ax.last_hb is None else now - ax.last_hb

    def reset(self) -> None:
        """Fault reset and the enable sequence for every drive; raises :class:`DriveError`."""
        with self._lock:
            self.enabled = False
        for ax in self.axes:
            if self._heartbeat_age(ax, time.monotonic()) > self.config.bus.heartbeat_timeout_s:
                raise DriveError(
                    f'{ax.cfg.joint} (node {ax.cfg.node_id}): no heartbeat; '
                    f'the drive is not on the bus, not re-enabling'
                )
        self._enable_all(allow_fault_reset=True)

    def shutdown(self) -> List[str]:
        """Zero torque, quick stop, disable voltage, confirm, NMT pre-operational, close.

        Returns one line per drive saying the state it was left in.
        """
        if self._closed:
            return ['already shut down']
        self._closed = True
        lines = []
        with self._lock:
            self.enabled = False
            self._stop_cycles = 0
            try:
                self._send_rpdos()
                if self.config.bus.sync == 'producer':
                    self.network.sync.transmit()
            except Exception:
                pass
        for ax in self.axes:
            j = ax.cfg
            try:
                self._write(ax, c.OBJ_TARGET_TORQUE, 0, optional=True)
                self._write(ax, c.OBJ_CONTROLWORD, c.CW_QUICK_STOP, optional=True)
                self._write(ax, c.OBJ_CONTROLWORD, c.CW_DISABLE_VOLTAGE)
                state = c.decode_statusword(self._read(ax, c.OBJ_STATUSWORD))
                ax.node.nmt.state = 'PRE-OPERATIONAL'
                lines.append(f'{j.joint} (node {j.node_id}): disabled, {state.value}')
            except (DriveError, ValueError) as exc:
                lines.append(f'{j.joint} (node {j.node_id}): could not confirm the disable: {exc}')
        try:
            self.network.disconnect()
        except Exception:
            pass
        if self.warn in self._library_log.sinks:
            self._library_log.sinks.remove(self.warn)
        return lines


def _monotonic_of(timestamp: Optional[float]) -> float:
    """python-can stamps frames with time.time(); map to the monotonic clock."""
    if timestamp is None:
        return -1e9
    return time.monotonic() - (time.time() - timestamp)
