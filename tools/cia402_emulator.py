"""CiA 402 drive emulator: a TEST FIXTURE, not product code.

Emulates the servo drives of a two-finger DC-motor gripper on a CAN bus, for
testing ``cia402_driver`` without hardware. Each drive is a ``canopen``
:class:`~canopen.LocalNode` (a CANopen slave: SDO server, NMT slave with
heartbeat, EMCY producer, PDOs as the master maps them) with the CiA 402
objects the driver uses, and behind it the DC-motor + finger law of
``dc_motor_driver`` (:func:`soft_gripper.core.dc_motor.dc_motor_step`) on
the joint side, with the gear ratio, encoder, rated torque and mounting
sign of the drive parameter file in between — written here independently
of ``soft_gripper.drives.cia402``'s conversions::

    motor torque  τ_m = s · t‰ · τ_r / 1000      (only in Operation enabled)
    joint torque  τ   = N · τ_m
    counts        = round(s · θ · N · cpr / 2π)

What it reproduces of real drives (what a driver must handle):

* the power state machine, refusing illegal transitions (e.g. *enable
  operation* from *Switch on disabled* leaves the state as it is), with
  fault reset on the rising edge of controlword bit 7;
* a fault (``inject_fault``): *Fault reaction active* → *Fault*, the error
  code in 0x603F, the error register 0x1001 and an EMCY message;
* a lost drive (``lose_heartbeat``): it stops its heartbeat and stops
  answering anything (a cut cable or a drive that lost its logic supply);
* late SYNC: in Operation enabled it watches the SYNC it follows and, with
  none for ``sync_timeout_s``, faults with EMCY 0x8100 (communication),
  like a drive whose cyclic set-points stopped.

The motor integrates the wall time between SYNCs (a real motor does not
wait for the bus); the torque is applied at SYNC (synchronous RPDO).

Cross-process use (``python tools/cia402_emulator.py --config FILE``): the
emulator is also a USB-CAN adapter. It opens a pseudo-terminal pair and
speaks SLCAN (the Lawicel ASCII protocol of many USB-CAN adapters) on the
master side; the driver opens the slave side, ``/dev/pts/N``, with
python-can's ``slcan`` interface exactly as it would open ``/dev/ttyACM0``.
It prints ``SLCAN adapter on /dev/pts/N`` when ready. Scripted events:
``--inject fault@T[:node[:code]]`` and ``--inject heartbeat@T[:node]`` (T in
seconds after the drive first reaches Operation enabled).
"""

from __future__ import annotations

import argparse
import collections
import math
import os
import signal
import sys
import threading
import time
import tty
from pathlib import Path
from typing import Callable, Dict, List, Optional

import can
import canopen
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from soft_gripper.core.dc_motor import dc_motor_step  # noqa: E402
from soft_gripper.drives import cia402 as c  # noqa: E402
from soft_gripper.drives.canopen_master import cia402_object_dictionary  # noqa: E402
from soft_gripper.drives.host import change_priority  # noqa: E402

S = c.State
EMCY_SYNC_LATE = 0x8100


class EmulatedDrive:
    """One CiA 402 drive with its motor, gearbox and finger.

    Parameters
    ----------
    network : canopen.Network
        Connected network the drive lives on.
    joint : cia402.JointDrive
        Its entry of the parameter file (node id, gear, encoder, rated torque, sign).
    inertia, damping : float
        Joint-side J (kg·m²) and b (N·m·s/rad) of motor + gearbox + finger. The
        defaults (0.5, 20) keep the paper's PID (K_P = 300, K_D = 14) stable with the
        tens of milliseconds of loop delay that Python processes over DDS reach on a
        loaded two-core machine (closed loop J s² + (b + K_D) s + K_P: poles at
        −10 and −58 1/s, no overshoot); with dc_motor_driver's 0.05/0.05 the delayed
        derivative term oscillates.
    supported_modes : int
        0x6502 (default: CST and profile torque).
    sync_timeout_s : float
        Late-SYNC fault threshold in Operation enabled.
    log : callable(str)
    """

    def __init__(
        self,
        network: canopen.Network,
        joint: c.JointDrive,
        *,
        inertia: float = 0.5,
        damping: float = 20.0,
        supported_modes: int = (1 << 9) | (1 << 3),
        sync_timeout_s: float = 0.5,
        q0: float = 0.0,
        log: Callable[[str], None] = print,
    ) -> None:
        self.j, self.J, self.b, self.log = joint, inertia, damping, log
        self.network = network
        self.sync_timeout_s = sync_timeout_s
        self.lock = threading.RLock()
        self.node = canopen.LocalNode(joint.node_id, cia402_object_dictionary(joint.node_id))
        network.add_node(self.node)
        self.q, self.w = np.array([q0]), np.zeros(1)
        self.state = S.SWITCH_ON_DISABLED
        self.mode = 0
        self.supported = supported_modes
        self.target_pm = 0
        self.applied_pm = 0
        self.error_code = 0
        self.error_register = 0
        self.controlword = 0
        self.last_sync: Optional[float] = None
        self.sync_armed = False
        self.enabled_at: Optional[float] = None
        self.silent = False
        self.syncs = 0
        self.refused: List[str] = []
        self.answer_delay_syncs = 0
        self.backlog = collections.deque()
        self.transitions: List[str] = []
        st = self.node.sdo
        st[c.OBJ_DEVICE_TYPE].raw = 0x00020192  # CiA 402, servo drive
        st[c.OBJ_SUPPORTED_MODES].raw = supported_modes
        st[c.OBJ_MOTOR_RATED_TORQUE].raw = int(round(joint.rated_torque_nm * 1000))
        self.node.add_read_callback(self._on_read)
        self.node.add_write_callback(self._on_write)
        # every frame the drive sends goes through _send, which drops it once the drive is
        # silent: an SDO answer computed just before the silence must not leave after it
        self.node.sdo.send_response = lambda data, cob=self.node.sdo.tx_cobid: self._send(cob, data)
        network.subscribe(0x80, self._on_sync)
        network.subscribe(0, self._on_nmt)
        self._rpdo_subscribed: List = []

    # ---------------------------------------------------------------- physics
    def counts(self) -> int:
        j = self.j
        return int(round(j.direction * self.q[0] * j.gear_ratio * j.counts_per_rev / (2 * math.pi)))

    def velocity_units(self) -> int:
        j = self.j
        motor_rev_s = j.direction * self.w[0] * j.gear_ratio / (2 * math.pi)
        if j.velocity_unit == 'rpm':
            return int(round(motor_rev_s * 60.0))
        return int(round(motor_rev_s * j.counts_per_rev))

    def joint_torque(self) -> float:
        """Joint torque now applied, N·m (0 unless Operation enabled)."""
        if self.state is not S.OPERATION_ENABLED:
            return 0.0
        j = self.j
        return j.gear_ratio * j.direction * self.applied_pm * j.rated_torque_nm / 1000.0

    def advance(self, now: float) -> None:
        if self.last_sync is not None:
            dt = min(max(now - self.last_sync, 0.0), 0.5)
            self.q, self.w = dc_motor_step(
                self.q, self.w, [self.joint_torque()], dt, self.J, self.b
            )

    # ---------------------------------------------------------------- state machine
    def _go(self, new: S, why: str) -> None:
        if new is not self.state:
            line = f'node {self.j.node_id}: {self.state.value} -> {new.value} ({why})'
            self.transitions.append(line)
            self.log(line)
            self.state = new
            if new is S.OPERATION_ENABLED:
                self.sync_armed = False
                self.enabled_at = self.enabled_at or time.monotonic()

    def apply_controlword(self, cw: int) -> None:
        """CiA 402 transitions for controlword ``cw``; anything else is refused."""
        with self.lock:
            rising_reset = bool(cw & 0x80) and not (self.controlword & 0x80)
            changed = cw != self.controlword
            self.controlword = cw
            st = self.state
            b = cw & 0x0F
            new, why = None, ''
            if st is S.FAULT:
                if rising_reset:
                    new, why = S.SWITCH_ON_DISABLED, 'fault reset, 15'
                    self.error_code = self.error_register = 0
            elif st in (S.FAULT_REACTION_ACTIVE, S.NOT_READY_TO_SWITCH_ON):
                pass
            elif not b & 0x2:  # disable voltage
                if st is not S.SWITCH_ON_DISABLED:
                    new, why = S.SWITCH_ON_DISABLED, 'disable voltage'
            elif not b & 0x4:  # quick stop
                if st is S.OPERATION_ENABLED:
                    new, why = S.QUICK_STOP_ACTIVE, 'quick stop, 11'
                elif st in (S.READY_TO_SWITCH_ON, S.SWITCHED_ON):
                    new, why = S.SWITCH_ON_DISABLED, 'quick stop, 7/10'
            elif b & 0x7 == 0x6:  # shutdown
                if st in (S.SWITCH_ON_DISABLED, S.SWITCHED_ON, S.OPERATION_ENABLED):
                    new, why = S.READY_TO_SWITCH_ON, 'shutdown, 2/6/8'
            elif b == 0x7:  # switch on / disable op
                if st is S.READY_TO_SWITCH_ON:
                    new, why = S.SWITCHED_ON, 'switch on, 3'
                elif st is S.OPERATION_ENABLED:
                    new, why = S.SWITCHED_ON, 'disable operation, 5'
            elif b == 0xF:  # enable operation
                if st is S.SWITCHED_ON:
                    new, why = S.OPERATION_ENABLED, 'enable operation, 4'
                elif st is S.READY_TO_SWITCH_ON:
                    new, why = S.OPERATION_ENABLED, 'switch on + enable operation, 3+4'
            if new is not None:
                self._go(new, why)
            elif changed and b & 0x6 == 0x6 and not (st is S.OPERATION_ENABLED and b == 0xF):
                line = (
                    f'node {self.j.node_id}: controlword 0x{cw:04X} refused in '
                    f'{st.value} (no transition)'
                )
                if not (st is S.FAULT and cw & 0x80 and not rising_reset):
                    self.refused.append(line)
                    self.log(line)

    def statusword(self) -> int:
        sw = c.STATE_STATUSWORDS[self.state] | c.SW_REMOTE
        if self.state in (
            S.SWITCHED_ON,
            S.OPERATION_ENABLED,
            S.QUICK_STOP_ACTIVE,
            S.FAULT_REACTION_ACTIVE,
        ):
            sw |= c.SW_VOLTAGE_ENABLED
        return sw

    def inject_fault(self, code: int = 0x2310, why: str = 'injected') -> None:
        """Fault reaction → Fault, error code, EMCY (as a drive tripping on over-current)."""
        with self.lock:
            self.advance(time.monotonic())
            self.last_sync = time.monotonic()
            self._go(S.FAULT_REACTION_ACTIVE, f'fault 0x{code:04X}: {why}, 13')
            self.error_code = code
            self.error_register = (
                0x01
                | (0x02 if code & 0xF000 == 0x2000 else 0)
                | (0x10 if code & 0xF000 == 0x8000 else 0)
            )
            self.applied_pm = 0
            self._go(S.FAULT, 'fault reaction done, 14')
            if not self.silent:
                self.node.emcy.send(code, self.error_register)

    def lose_heartbeat(self) -> None:
        """Stop the heartbeat and stop answering (a drive gone from the bus).

        Atomic under :attr:`lock` with everything that sends (:meth:`_send`): from
        here on not one frame of this node reaches the bus — a real drive without logic
        supply sends nothing, in particular no statusword of the state it fell into.
        """
        with self.lock:
            self.log(f'node {self.j.node_id}: heartbeat lost (drive gone silent)')
            self.silent = True
            beat = getattr(self.node.nmt, '_send_task', None)
            self.node.nmt.stop_heartbeat()
            # python-can's cyclic sender may be past its stop check: wait for its thread,
            # so that no heartbeat leaves after this point either
            thread = getattr(getattr(beat, '_task', None), 'thread', None)
            if thread is not None and thread is not threading.current_thread():
                thread.join(1.0)
            self.network.unsubscribe(self.node.sdo.rx_cobid, self.node.sdo.on_request)
            self.advance(time.monotonic())
            self.applied_pm = 0
            self.state = S.NOT_READY_TO_SWITCH_ON  # power stage off, no logic

    def _send(self, cob_id: int, data: bytes) -> None:
        """Put one frame on the bus, unless the drive went silent (checked under the lock)."""
        with self.lock:
            if not self.silent:
                self.network.send_message(cob_id, data)

    # ---------------------------------------------------------------- CANopen callbacks
    def _on_read(self, index, subindex, od):
        with self.lock:
            value = {
                c.OBJ_STATUSWORD: self.statusword,
                c.OBJ_POSITION_ACTUAL: self.counts,
                c.OBJ_VELOCITY_ACTUAL: self.velocity_units,
                c.OBJ_MODES_DISPLAY: lambda: self.mode,
                c.OBJ_ERROR_CODE: lambda: self.error_code,
                c.OBJ_ERROR_REGISTER: lambda: self.error_register,
                c.OBJ_TORQUE_ACTUAL: lambda: (
                    self.applied_pm if self.state is S.OPERATION_ENABLED else 0
                ),
                c.OBJ_CONTROLWORD: lambda: self.controlword,
            }.get(index)
            return value() if value is not None else None

    def _on_write(self, index, subindex, od, data):
        value = od.decode_raw(data)
        if index == c.OBJ_CONTROLWORD:
            self.apply_controlword(value)
        elif index == c.OBJ_MODES_OF_OPERATION:
            bit = c.SUPPORTED_MODE_BITS.get(value)
            if bit is None or not self.supported >> bit & 1:
                from canopen.sdo import SdoAbortedError

                raise SdoAbortedError(0x06090030)  # value range exceeded
            with self.lock:
                self.mode = value
        elif index == c.OBJ_TARGET_TORQUE:
            with self.lock:
                self.target_pm = value

    def _on_nmt(self, can_id, data, timestamp):
        cmd, target = data[0], data[1]
        if target not in (0, self.j.node_id) or self.silent:
            return
        if cmd == 0x01:  # start remote node: take the PDO mapping
            with self.lock:
                for cob, cb in self._rpdo_subscribed:
                    self.network.unsubscribe(cob, cb)
                self._rpdo_subscribed = []
                self.node.tpdo.read()
                self.node.rpdo.read()
                for m in self.node.rpdo.map.values():
                    if m.enabled:
                        self._rpdo_subscribed.append((m.cob_id, m.on_message))
                for m in self.node.tpdo.map.values():  # a slave does not receive its TPDOs
                    if m.enabled:
                        self.network.unsubscribe(m.cob_id, m.on_message)

    def _take_rpdos(self) -> None:
        for m in self.node.rpdo.map.values():
            if not (m.enabled and m.is_received):
                continue
            m.is_received = False
            for var in m.map:
                if var.index == c.OBJ_CONTROLWORD:
                    self.apply_controlword(var.raw)
                elif var.index == c.OBJ_TARGET_TORQUE:
                    self.target_pm = var.raw

    def _on_sync(self, can_id, data, timestamp):
        now = time.monotonic()
        with self.lock:
            # (checked under the lock: a SYNC handled while lose_heartbeat runs would
            # otherwise answer with the statusword of the silent drive, 0x0200)
            if self.silent:
                return
            self.syncs += 1
            self.advance(now)  # the torque held since the previous SYNC
            self.last_sync = now
            self._take_rpdos()
            if self.state is S.QUICK_STOP_ACTIVE:  # option code 2: stop, then disable
                self._go(S.SWITCH_ON_DISABLED, 'quick stop done, 12')
            if self.state is S.OPERATION_ENABLED:
                self.sync_armed = True
                self.applied_pm = max(-c.INT16_MAX, min(c.INT16_MAX, self.target_pm))
                lim = self.node.sdo[c.OBJ_MAX_TORQUE].raw
                self.applied_pm = max(-lim, min(lim, self.applied_pm))
            else:
                self.applied_pm = 0
            if self.node.nmt.state != 'OPERATIONAL':
                return
            frames = []
            for m in self.node.tpdo.map.values():
                if m.enabled and m.trans_type is not None and 1 <= m.trans_type <= 240:
                    for var in m.map:
                        var.raw = self._on_read(var.index, 0, None) or 0
                    frames.append((m.cob_id, bytes(m.data)))
            # answer_delay_syncs > 0: the answers come that many SYNCs late, as through an
            # adapter or a host that cannot keep up (a backlog of ever older positions)
            self.backlog.append(frames)
            while len(self.backlog) > self.answer_delay_syncs:
                for cob_id, data in self.backlog.popleft():
                    self._send(cob_id, data)

    def watch(self, now: float) -> None:
        """Late-SYNC watchdog (call every few ms)."""
        with self.lock:
            if (
                self.state is S.OPERATION_ENABLED
                and self.sync_armed
                and self.last_sync
                and now - self.last_sync > self.sync_timeout_s
            ):
                self.log(
                    f'node {self.j.node_id}: SYNC late by {now - self.last_sync:.3f} s '
                    f'(> {self.sync_timeout_s} s)'
                )
                self.inject_fault(EMCY_SYNC_LATE, 'SYNC late')


class DriveEmulator:
    """The drives of a parameter file on one network, with their watchdog thread.

    Parameters
    ----------
    config : cia402.DriveConfig
    bus : can.BusABC
        The emulator's side of the bus (e.g. ``can.Bus(interface='virtual', channel=...)``).
    **drive_kwargs
        Passed to every :class:`EmulatedDrive`.
    """

    def __init__(self, config: c.DriveConfig, bus, log=print, **drive_kwargs) -> None:
        self.network = canopen.Network(bus)
        self.network.connect()
        self.drives: Dict[str, EmulatedDrive] = {}
        for j in config.joints:
            self.drives[j.joint] = EmulatedDrive(self.network, j, log=log, **drive_kwargs)
        for d in self.drives.values():
            d.node.nmt.state = 'INITIALISING'  # boot-up message; heartbeat once 0x1017 set
            d.node.nmt.state = 'PRE-OPERATIONAL'
        self.events: List = []  # (before the thread that reads them starts)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True)
        self._thread.start()

    def by_node(self, node_id: int) -> EmulatedDrive:
        return next(d for d in self.drives.values() if d.j.node_id == node_id)

    def _watch(self) -> None:
        while not self._stop.wait(0.005):
            now = time.monotonic()
            for d in self.drives.values():
                d.watch(now)
            for ev in list(self.events):
                kind, t, node, code = ev
                d = self.by_node(node)
                if d.enabled_at is not None and now - d.enabled_at >= t:
                    self.events.remove(ev)
                    if kind == 'fault':
                        d.inject_fault(code)
                    else:
                        d.lose_heartbeat()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(1.0)
        for d in self.drives.values():
            d.node.nmt.stop_heartbeat()
        self.network.disconnect()


# ------------------------------------------------------------------ SLCAN adapter on a pty
class SlcanPtyAdapter:
    """A USB-CAN adapter speaking SLCAN on a pseudo-terminal, bridged to a python-can bus.

    The host opens :attr:`path` (``/dev/pts/N``) with python-can's ``slcan``
    interface. Frames written by the host (``tIIILDD..\\r``) go onto
    ``bus``; frames on ``bus`` are written to the host in the same format;
    adapter commands (``S``, ``O``, ``C``, ``V``, ...) are acknowledged with
    ``\\r``, as an adapter does.
    """

    def __init__(self, bus) -> None:
        self.bus = bus
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        tty.setraw(self.master)
        self.path = os.ttyname(self.slave)
        self._stop = threading.Event()
        self._wlock = threading.Lock()
        self.frames_in = self.frames_out = 0
        for target in (self._from_host, self._to_host):
            threading.Thread(target=target, daemon=True).start()

    def _write(self, text: bytes) -> None:
        with self._wlock:
            os.write(self.master, text)

    def _from_host(self) -> None:
        buf = b''
        while not self._stop.is_set():
            try:
                chunk = os.read(self.master, 4096)
            except OSError:
                time.sleep(0.01)  # no host has the slave side open yet
                continue
            buf += chunk
            while b'\r' in buf:
                line, buf = buf.split(b'\r', 1)
                self._line(line.decode('ascii', 'replace'))

    def _line(self, s: str) -> None:
        if not s:
            return
        if s[0] in 'tT':
            ext = s[0] == 'T'
            n = 8 if ext else 3
            can_id, dlc = int(s[1 : 1 + n], 16), int(s[1 + n])
            data = bytes.fromhex(s[2 + n : 2 + n + 2 * dlc])
            self.bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=ext))
            self.frames_in += 1
        elif s[0] == 'V':
            self._write(b'V1013\r')
        else:
            self._write(b'\r')

    def _to_host(self) -> None:
        while not self._stop.is_set():
            msg = self.bus.recv(0.1)
            if msg is None:
                continue
            if msg.is_extended_id:
                head = f'T{msg.arbitration_id:08X}{msg.dlc}'
            else:
                head = f't{msg.arbitration_id:03X}{msg.dlc}'
            self._write((head + bytes(msg.data).hex().upper() + '\r').encode())
            self.frames_out += 1

    def close(self) -> None:
        self._stop.set()


def _parse_inject(text: str):
    kind, _, rest = text.partition('@')
    parts = rest.split(':')
    t = float(parts[0])
    node = int(parts[1]) if len(parts) > 1 else 1
    code = int(parts[2], 0) if len(parts) > 2 else 0x2310
    if kind not in ('fault', 'heartbeat'):
        raise argparse.ArgumentTypeError(f'--inject {text!r}: kind must be fault or heartbeat')
    return kind, t, node, code


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description='CiA 402 drive emulator (test fixture) on an SLCAN pseudo-terminal'
    )
    ap.add_argument('--config', default='emulated', help='drive parameter file')
    ap.add_argument('--inertia', type=float, default=0.5, help='joint-side J, kg·m²')
    ap.add_argument('--damping', type=float, default=20.0, help='b, N·m·s/rad')
    ap.add_argument('--sync-timeout-s', type=float, default=0.5)
    ap.add_argument('--no-cst', action='store_true', help='offer profile torque only')
    ap.add_argument('--inject', type=_parse_inject, action='append', default=[])
    ap.add_argument(
        '--nice', type=int, default=-10, help='scheduling priority change (see below; 0 = none)'
    )
    a = ap.parse_args(argv)
    cfg = c.load_drive_config(a.config)
    channel = f'cia402-emulator-{os.getpid()}'
    bridge = can.Bus(interface='virtual', channel=channel)
    drives_bus = can.Bus(interface='virtual', channel=channel)

    def log(line):
        print(f'[{time.monotonic():.4f}] {line}', flush=True)

    # Real drives and adapters run on their own processors; this process stands for them but
    # shares the host's cores with the processes under test. Starved on a loaded machine, it
    # answers SYNCs in late bursts and integrates the motor over the gap with a stale torque
    # — faults of the fixture, not of the driver. A higher priority (where permitted) keeps
    # it closer to hardware; without the permission it runs as it is and says so.
    log(change_priority(a.nice))

    modes = (1 << 3) if a.no_cst else (1 << 9) | (1 << 3)
    emu = DriveEmulator(
        cfg,
        drives_bus,
        log=log,
        inertia=a.inertia,
        damping=a.damping,
        sync_timeout_s=a.sync_timeout_s,
        supported_modes=modes,
    )
    emu.events.extend(a.inject)
    adapter = SlcanPtyAdapter(bridge)
    log(f'SLCAN adapter on {adapter.path}')
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    done.wait()
    adapter.close()
    emu.close()
    log('emulator stopped')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
