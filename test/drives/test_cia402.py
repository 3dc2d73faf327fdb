"""CiA 402 without ROS: the protocol module, and the master against emulated drives on
python-can's in-process ``virtual`` bus (tools/cia402_emulator.py, a test fixture)."""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from deps import require

can = require('can')

from soft_gripper.drives import cia402 as c  # noqa: E402

TOOLS = Path(__file__).resolve().parents[2] / 'tools'
sys.path.insert(0, str(TOOLS))
from cia402_emulator import DriveEmulator  # noqa: E402

S = c.State
_channels = itertools.count()


# ----------------------------------------------------------------- protocol, no bus
def test_statusword_decoding_follows_the_cia402_table():
    # the statusword bit patterns of CiA 402 (bits 0-3, 5, 6), with other bits set as noise
    table = {
        0x0000: S.NOT_READY_TO_SWITCH_ON,
        0x0040: S.SWITCH_ON_DISABLED,
        0x0021: S.READY_TO_SWITCH_ON,
        0x0023: S.SWITCHED_ON,
        0x0027: S.OPERATION_ENABLED,
        0x0007: S.QUICK_STOP_ACTIVE,
        0x000F: S.FAULT_REACTION_ACTIVE,
        0x0008: S.FAULT,
    }
    for sw, state in table.items():
        for noise in (0, 0x0010, 0x0290, 0xFE90):
            assert c.decode_statusword(sw | noise) is state, hex(sw | noise)
    with pytest.raises(ValueError, match='statusword 0x0001 matches no CiA 402 state'):
        c.decode_statusword(0x0001)


def test_enable_steps_and_mode_choice():
    assert c.enable_step(S.FAULT, True) == c.CW_FAULT_RESET
    assert c.enable_step(S.FAULT, False) is None
    assert [
        c.enable_step(s, False)
        for s in (S.SWITCH_ON_DISABLED, S.READY_TO_SWITCH_ON, S.SWITCHED_ON, S.OPERATION_ENABLED)
    ] == [0x06, 0x07, 0x0F, None]
    assert c.choose_torque_mode((1 << 9) | (1 << 3)) == c.MODE_CST
    assert c.choose_torque_mode(1 << 3) == c.MODE_PROFILE_TORQUE
    assert c.choose_torque_mode((1 << 7) | (1 << 8)) is None  # CSP + CSV only
    assert c.emcy_text(0x2310) == 'continuous over-current'
    assert c.emcy_text(0x2399) == 'current, device output side'  # falls back to the class
    assert c.emcy_text(0x8130) == 'life guard error or heartbeat error'


def test_unit_conversions_with_gear_ratio_and_sign():
    j = c.JointDrive(
        'j',
        1,
        gear_ratio=84.0,
        counts_per_rev=2048,
        torque_constant_nm_per_a=0.03,
        rated_torque_nm=0.2,
        direction=-1,
        max_joint_torque_nm=60.0,
        velocity_unit='rpm',
    )
    # one joint turn = 84 motor turns = 84·2048 counts, of the opposite sign
    assert j.counts_to_rad(-84 * 2048) == pytest.approx(2 * math.pi, rel=1e-15)
    assert j.rad_to_counts(math.radians(10.0)) == round(-84 * 2048 / 36.0)
    for q in (-0.7, -1e-3, 0.0, 0.25, 0.6981):
        assert abs(j.counts_to_rad(j.rad_to_counts(q)) - q) <= j.rad_per_count / 2
    # 60 motor rpm = 1 motor rev/s = 2π/84 rad/s at the joint, sign reversed
    assert j.velocity_to_rad_s(60) == pytest.approx(-2 * math.pi / 84)
    # joint 1 N·m = motor 1/84 N·m = (1/84)/0.2·1000 ‰ of rated torque
    assert j.torque_to_permille(1.0) == -round(1000 / (84 * 0.2))
    for tau in (-50.0, -1.0, 0.3, 12.5):
        assert abs(j.permille_to_torque(j.torque_to_permille(tau)) - tau) <= j.nm_per_permille / 2
    # saturation at max_joint_torque_nm (0x6072)
    assert j.max_torque_permille == math.floor(60.0 / (84 * 0.2 / 1000))
    assert j.torque_to_permille(1e6) == -j.max_torque_permille


def test_parameter_file_errors_name_file_key_and_value(tmp_path):
    good = c.load_drive_config('emulated')
    assert [j.joint for j in good.joints] == ['right_finger_joint', 'left_finger_joint']
    assert good.joint('left_finger_joint').min_position_rad == pytest.approx(math.radians(-40))
    assert c.load_drive_config('epos4').bus.interface == 'socketcan'
    import yaml

    base = yaml.safe_load(Path(good.source).read_text())
    cases = [
        (('joints', 'left_finger_joint', 'direction'), 2, 'direction = 2: must be within'),
        (('joints', 'left_finger_joint', 'node_id'), 1, 'node ids must be distinct'),
        (('joints', 'right_finger_joint', 'gear_ratio'), 'ten', "gear_ratio = 'ten': must be a"),
        (('joints', 'right_finger_joint', 'velocity_unit'), 'rad/s', 'must be one of'),
        (('joints', 'right_finger_joint', 'gear'), 10, 'gear = 10: unknown key'),
        (('bus', 'sync'), 'sometimes', "bus.sync = 'sometimes': must be one of"),
        (('bus', 'heartbeat_timeout_s'), 0.01, 'must exceed the heartbeat period'),
        (('bus', 'max_lag_s'), 0.0, 'bus.max_lag_s = 0.0: must be within'),
    ]
    for keys, value, msg in cases:
        data = yaml.safe_load(yaml.safe_dump(base))
        d = data
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value
        f = tmp_path / 'bad.yaml'
        f.write_text(yaml.safe_dump(data))
        with pytest.raises(c.DriveConfigError, match=msg) as e:
            c.load_drive_config(f)
        assert str(f) in str(e.value)
    del base['joints']['right_finger_joint']['rated_torque_nm']
    f.write_text(yaml.safe_dump(base))
    with pytest.raises(
        c.DriveConfigError, match='right_finger_joint.rated_torque_nm = None: missing'
    ):
        c.load_drive_config(f)
    with pytest.raises(c.DriveConfigError, match='joints.elbow = None: missing'):
        c.load_drive_config('emulated', ['elbow', 'right_finger_joint'])


def test_the_lag_limit_is_the_drive_files_time_in_periods_of_at_least_ten(rig):
    cfg = c.load_drive_config('emulated')
    for lag_s, period_s, periods in ((0.1, 0.005, 20), (0.5, 0.005, 100), (0.01, 0.005, 10)):
        bus = dataclasses.replace(cfg.bus, max_lag_s=lag_s)
        master, _, _ = rig(dataclasses.replace(cfg, bus=bus), period_s=period_s)
        assert master.max_lag == periods, (lag_s, period_s)


def test_protocol_module_needs_neither_ros_nor_can():
    code = (
        'import sys, soft_gripper.drives.cia402; '
        'print(sorted(n for n in sys.modules if n.split(".")[0] in '
        '("rclpy", "can", "canopen")))'
    )
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == '[]', (out.stdout, out.stderr)


# ----------------------------------------------------------------- master + emulator
def _real_bus_lag(cfg):
    return dataclasses.replace(cfg, bus=dataclasses.replace(cfg.bus, max_lag_s=0.1))


@pytest.fixture
def rig():
    """A master and two emulated drives on a fresh virtual bus; both closed at the end."""
    from soft_gripper.drives.canopen_master import Cia402Master

    made = []

    def make(cfg=None, period_s=0.002, warn=None, **emu_kwargs):
        # the lag limit of a real bus (emulated.yaml widens it for the emulator as a separate
        # process on a loaded host; here the tests provoke and time the lag themselves)
        cfg = cfg or _real_bus_lag(c.load_drive_config('emulated'))
        ch = f'cia402-test-{next(_channels)}'
        log = []
        emu = DriveEmulator(
            cfg, can.Bus(interface='virtual', channel=ch), log=log.append, **emu_kwargs
        )
        master = Cia402Master(
            cfg, period_s, bus=can.Bus(interface='virtual', channel=ch), log=log.append, warn=warn
        )
        master.test_channel = ch  # for a third party on the same bus
        made.append((master, emu))
        return master, emu, log

    yield make
    for master, emu in made:
        master.shutdown()
        emu.close()


def _run(master, torques, seconds, period_s=0.002, stop_on_fault=True):
    """Cycle at ~period_s for ``seconds``; return the first fault the master reports."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        master.cycle(torques)
        time.sleep(period_s)
        f = master.check()
        if f is not None and stop_on_fault:
            master.stop(f)
            return f
    return None


def _cycle_until_fault(master, torques, timeout_s, period_s=0.002):
    """Cycle until the master reports a fault (returned, not latched) or ``timeout_s``."""
    end = time.monotonic() + timeout_s
    fault = None
    while fault is None and time.monotonic() < end:
        master.cycle(torques)
        time.sleep(period_s)
        fault = master.check()
    return fault


def test_enable_sequence_mode_selection_and_refused_transitions(rig):
    master, emu, log = rig()
    d1 = emu.by_node(1)
    # the emulated drive refuses an illegal transition: enable operation from Switch on disabled
    d1.apply_controlword(c.CW_ENABLE_OPERATION)
    assert d1.state is S.SWITCH_ON_DISABLED and 'refused in Switch on disabled' in d1.refused[-1]
    d1.apply_controlword(c.CW_DISABLE_VOLTAGE)
    master.start()
    for d in emu.drives.values():
        assert d.state is S.OPERATION_ENABLED and d.mode == c.MODE_CST
        assert [t.split('(')[1].rstrip(')') for t in d.transitions] == [
            'shutdown, 2/6/8',
            'switch on, 3',
            'enable operation, 4',
        ]
        assert d.node.sdo[c.OBJ_COMM_CYCLE_PERIOD].raw == 2000  # µs
        assert d.node.sdo[c.OBJ_HEARTBEAT_PRODUCER].raw == 20
    assert any('mode 10 (cyclic synchronous torque)' in line for line in log)
    # profile torque where CST is absent
    master2, emu2, log2 = rig(supported_modes=1 << 3)
    master2.start()
    assert all(d.mode == c.MODE_PROFILE_TORQUE for d in emu2.drives.values())
    assert any('mode 4 (profile torque)' in line for line in log2)


def test_start_refuses_a_drive_without_a_torque_mode_or_with_another_rated_torque(rig):
    from soft_gripper.drives.canopen_master import DriveError

    master, emu, _ = rig(supported_modes=(1 << 7) | (1 << 8))
    with pytest.raises(
        DriveError,
        match=r'node 1\): supported drive modes 0x6502 = '
        r'0x00000180 lists neither',
    ):
        master.start()
    cfg = c.load_drive_config('emulated')
    other = dataclasses.replace(cfg.joints[1], rated_torque_nm=0.25)
    master, emu, _ = rig(dataclasses.replace(cfg, joints=(cfg.joints[0], other)))
    emu.by_node(2).node.sdo[c.OBJ_MOTOR_RATED_TORQUE].raw = 200
    with pytest.raises(
        DriveError,
        match=r'0x6076 is 200 mN·m, the parameter file says '
        r'rated_torque_nm = 0.25 N·m',
    ):
        master.start()


def test_a_drive_that_does_not_answer_is_named_with_what_to_check(rig):
    from soft_gripper.drives.canopen_master import Cia402Master, DriveError

    cfg = c.load_drive_config('emulated')
    missing = dataclasses.replace(cfg.joints[1], node_id=5)  # nobody on the bus has id 5
    master, emu, _ = rig()
    other = Cia402Master(
        dataclasses.replace(cfg, joints=(cfg.joints[0], missing)),
        0.002,
        bus=can.Bus(interface='virtual', channel=master.test_channel),
        log=lambda s: None,
    )
    try:
        with pytest.raises(
            DriveError,
            match=r'left_finger_joint \(node 5\): no SDO answer '
            r'while reading the device type 0x1000.*check '
            r'power, wiring and termination, the node id',
        ):
            other.start()
    finally:
        other.shutdown()


def test_counts_and_torque_scaling_round_trip_through_the_bus(rig):
    master, emu, _ = rig(inertia=0.1, damping=0.05)  # a light finger: it moves fast
    master.start()
    tau = [0.7, 0.7]
    assert _run(master, tau, 0.3) is None
    d1, d2 = emu.by_node(1), emu.by_node(2)
    # the torque each motor applies, from the emulator's own conversion (‰ of rated torque,
    # gear, sign), equals the commanded joint torque to one ‰ step
    for d, j in ((d1, master.axes[0].cfg), (d2, master.axes[1].cfg)):
        assert abs(d.joint_torque() - 0.7) <= j.nm_per_permille / 2
    assert d2.applied_pm < 0 < d1.applied_pm  # the left motor is mounted mirrored
    # both fingers move the same way at the joint, and the master reads back the
    # emulator's joint angles and speeds to the encoder resolution
    master.cycle(tau)
    time.sleep(0.02)
    q, w = master.positions(), master.velocities()
    for k, d in enumerate((d1, d2)):
        assert q[k] > 0.01
        assert abs(q[k] - d.q[0]) < abs(d.w[0]) * 0.02 + 2 * master.axes[k].cfg.rad_per_count
        assert w[k] == pytest.approx(d.w[0], rel=0.1)
    assert master.torques() == pytest.approx([d.joint_torque() for d in (d1, d2)], abs=1e-12)


@pytest.mark.parametrize('what', ['fault', 'heartbeat', 'late_sync', 'position_limit', 'lag'])
def test_each_fault_ends_in_zero_torque_a_disabled_drive_and_a_named_cause(rig, what):
    # the drives' late-SYNC watchdog: short where the test provokes it, else far beyond what
    # a loaded machine stalls this loop (a 0.1 s watchdog faulted the other cases under load)
    sync_timeout_s = 0.3 if what == 'late_sync' else 5.0
    master, emu, log = rig(sync_timeout_s=sync_timeout_s)
    master.start()
    assert _run(master, [0.2, 0.2], 0.1) is None
    d1, d2 = emu.by_node(1), emu.by_node(2)
    if what == 'fault':
        d2.inject_fault(0x2310)
        want = (
            r'left_finger_joint \(node 2\): emcy: .*error code 0x2310 \(continuous over-current\)'
        )
    elif what == 'heartbeat':
        d2.lose_heartbeat()
        want = r'left_finger_joint \(node 2\): heartbeat: no heartbeat for 0\.\d+ s'
    elif what == 'late_sync':
        time.sleep(3 * sync_timeout_s)  # the master stalls: no SYNC for 3 sync timeouts
        want = r'emcy: .*error code 0x8100 \(communication\)'
    elif what == 'lag':
        d1.answer_delay_syncs = master.max_lag + 5  # its answers fall behind the SYNCs
        want = (
            r'right_finger_joint \(node 1\): lag: its answers trail the SYNCs by \d+ '
            r'periods \(limit \d+, bus\.max_lag_s = [\d.]+ s\) for 0\.\d+ s: the positions are stale'
        )
    else:
        want = r'right_finger_joint \(node 1\): position_limit: position 4\d\.\d\d° outside'
    t0 = time.monotonic()
    fault = _run(master, [0.2, 0.2] if what != 'position_limit' else [20.0, 0.0], 5.0)
    assert fault is not None, what
    assert re.search(want, fault.describe()), fault.describe()
    if what == 'heartbeat':  # detected within the heartbeat timeout (+ a loaded machine)
        assert time.monotonic() - t0 < master.config.bus.heartbeat_timeout_s + 0.5
    _run(master, [0.5, 0.5], 0.05, stop_on_fault=False)
    alive = [d for d in (d1, d2) if not d.silent]
    for d in alive:
        assert d.joint_torque() == 0.0 and d.state in (S.SWITCH_ON_DISABLED, S.FAULT), (
            d.j.node_id,
            d.state,
        )
    # latched: further torque commands change nothing until reset
    _run(master, [0.5, 0.5], 0.05, stop_on_fault=False)
    assert all(d.joint_torque() == 0.0 for d in alive)
    if what == 'lag':
        d1.answer_delay_syncs = 0  # the backlog drains
        _run(master, [0.0, 0.0], 0.05, stop_on_fault=False)
    if what == 'position_limit':
        # the finger is still outside its travel: re-enabled, the driver stops it again
        master.reset()
        again = _run(master, [0.0, 0.0], 0.2)
        assert again is not None and again.kind == 'position_limit', again
    elif what != 'heartbeat':
        master.reset()
        assert all(d.state is S.OPERATION_ENABLED for d in alive)
        assert _run(master, [0.0, 0.0], 0.05) is None
    else:
        from soft_gripper.drives.canopen_master import DriveError

        with pytest.raises(DriveError, match='no heartbeat; the drive is not on the bus'):
            master.reset()


def test_shutdown_disables_every_drive(rig):
    master, emu, _ = rig()
    master.start()
    _run(master, [0.3, -0.3], 0.05)
    lines = master.shutdown()
    assert lines == [
        'right_finger_joint (node 1): disabled, Switch on disabled',
        'left_finger_joint (node 2): disabled, Switch on disabled',
    ]
    assert all(
        d.state is S.SWITCH_ON_DISABLED and d.joint_torque() == 0.0 for d in emu.drives.values()
    )


def test_external_sync_is_followed_and_its_loss_stops_the_drives(rig):
    """bus.sync: external — another device produces SYNC; the master sends its RPDOs on
    each SYNC it sees, and a SYNC that stops for sync_timeout_periods is a fault."""
    cfg = c.load_drive_config('emulated')
    cfg = dataclasses.replace(
        cfg, bus=dataclasses.replace(cfg.bus, sync='external', sync_timeout_periods=25.0)
    )
    master, emu, _ = rig(cfg, period_s=0.002)
    master.start()
    producer = can.Bus(interface='virtual', channel=master.test_channel)
    try:
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            master.cycle([0.5, 0.5])  # latches the torque; sends nothing by itself
            producer.send(can.Message(arbitration_id=0x80, data=b'', is_extended_id=False))
            time.sleep(0.002)
            assert master.check() is None
        assert master.syncs_seen > 50
        for d in emu.drives.values():
            assert abs(d.joint_torque() - 0.5) <= 0.0168 / 2 + 1e-12
        # the producer stops: no SYNC for 25 periods (50 ms) is a fault
        t0 = time.monotonic()
        fault = _cycle_until_fault(master, [0.5, 0.5], 2.0)
        assert fault is not None and fault.kind == 'sync', fault
        assert 'no SYNC from the external producer for 0.' in fault.describe()
        assert time.monotonic() - t0 < 0.05 + 0.5  # bounded (loaded machine)
    finally:
        producer.shutdown()


def test_a_drive_gone_silent_sends_nothing_even_from_a_sync_it_was_answering(rig):
    """The emulator's lost drive is silent at once: a SYNC being handled when it goes
    silent is not answered with the statusword of the state it fell into (0x0200, *Not
    ready to switch on*, which the master would rightly report as a state fault)."""
    import threading

    master, emu, _ = rig()
    master.start()
    assert _run(master, [0.2, 0.2], 0.05) is None
    d1 = emu.by_node(1)
    spy = can.Bus(interface='virtual', channel=master.test_channel)
    try:
        # force the interleaving: the SYNC handler starts, then the drive goes silent
        with d1.lock:
            t = threading.Thread(target=d1._on_sync, args=(0x80, b'', time.time()))
            t.start()
            t.join(0.05)  # it waits for the lock the drive holds
            d1.lose_heartbeat()
            silent_since = time.time()  # (virtual-bus frames carry time.time())
        t.join(5.0)
        assert not t.is_alive()
        # and an SDO request arriving later is not answered either
        master.network.send_message(0x600 + 1, bytes([0x40, 0x41, 0x60, 0, 0, 0, 0, 0]))
        end = time.monotonic() + 0.3
        frames = []
        while time.monotonic() < end:
            msg = spy.recv(0.05)
            if msg is not None and msg.timestamp >= silent_since:
                frames.append(msg.arbitration_id)
        assert not {0x181, 0x281, 0x581, 0x701} & set(frames), [hex(f) for f in frames]
        assert 0x702 in frames  # while node 2 still beats
    finally:
        spy.shutdown()


def test_a_lost_drive_is_a_heartbeat_fault_without_raw_library_messages(rig, capfd):
    """The drive goes silent: the master reports the lost heartbeat (nothing the silent
    drive could not have sent), does not wait on an SDO to it, and nothing the canopen
    library logs (its SDO timeouts: 'Transfer aborted by client ...') reaches stderr."""
    import logging

    from soft_gripper.drives.canopen_master import DriveError

    warnings = []
    master, emu, log = rig(warn=warnings.append)
    master.start()
    assert _run(master, [0.2, 0.2], 0.1) is None
    emu.by_node(1).lose_heartbeat()
    fault = _cycle_until_fault(master, [0.2, 0.2], 5.0)
    assert fault is not None and fault.kind == 'heartbeat', fault
    hb = master.config.bus.heartbeat_timeout_s
    assert re.search(
        rf'right_finger_joint \(node 1\): heartbeat: no heartbeat for '
        rf'\d+\.\d+ s \(heartbeat_timeout_s = {hb} s\)',
        fault.describe(),
    )
    assert float(re.search(r'for (\d+\.\d+) s', fault.text).group(1)) >= hb  # (3 digits)
    t1 = time.monotonic()
    master.stop(fault)
    # the live drive got its quick stop by SDO; the lost one was not waited for (an SDO
    # timeout is 0.3 s)
    assert time.monotonic() - t1 < master.axes[0].node.sdo.RESPONSE_TIMEOUT
    assert emu.by_node(2).state is S.QUICK_STOP_ACTIVE  # by SDO, before any SYNC
    with pytest.raises(DriveError, match='no heartbeat; the drive is not on the bus'):
        master.reset()
    # Ctrl-C: the lost drive cannot confirm its disable, and says so in our words
    lines = master.shutdown()
    assert re.match(
        r'right_finger_joint \(node 1\): could not confirm the disable: .*no SDO '
        r'answer while writing 0x6040 = 0 \(waited 0\.3 s\); check power',
        lines[0],
    ), lines
    assert lines[1] == 'left_finger_joint (node 2): disabled, Switch on disabled'
    # another library record (not one the master also gets as an exception) becomes a
    # warning saying where and when it came from
    logging.getLogger('canopen.network').error('An error has caused receiving of messages to stop')
    out, err = capfd.readouterr()
    assert 'Transfer aborted' not in out + err and 'SDO' not in err, err
    assert master._library_log.dropped >= 1  # the SDO timeouts of the shutdown
    assert warnings == [], warnings  # the master closed: it no longer takes the records
    assert re.search(
        r'CAN stack \(canopen\.network, error at \d\d:\d\d:\d\d\.\d{3}\): An '
        r'error has caused receiving',
        err,
    ), err


def test_a_stall_whose_backlog_drains_is_not_a_lag_fault(rig):
    """The drives' side stalls (a starved process, an adapter that buffers) for more than
    max_lag SYNCs, then answers them all at once: the backlog drains within a few ms, so
    the positions were stale for the stall only — no lag fault (a backlog that persists
    is one: test_each_fault_ends_in_zero_torque_a_disabled_drive_and_a_named_cause[lag])."""
    master, emu, _ = rig()
    master.start()
    assert _run(master, [0.2, 0.2], 0.05) is None
    d1 = emu.by_node(1)
    with d1.lock:  # the emulator's receive thread waits in node 1's SYNC handler
        for _ in range(master.max_lag + 10):
            master.cycle([0.2, 0.2])
            time.sleep(0.002)
            assert master.check() is None
        assert min(master.lags()) > master.max_lag
    worst = 0
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        master.cycle([0.2, 0.2])
        time.sleep(0.002)
        assert master.check() is None, master.lags()
        worst = max(worst, max(master.lags()))
    assert max(master.lags()) <= 2, master.lags()  # drained


# ----------------------------------------------------------------- a signal during a send
def _slcan_frames_under_a_signal_storm(n: int, wrap: bool):
    """Send ``n`` SYNC frames on a real SLCAN bus over a pty while another process floods
    this one with SIGUSR1; returns (send errors, frames the far end received)."""
    import os
    import pty
    import signal
    import threading
    import tty

    from soft_gripper.drives.canopen_master import tolerate_interrupted_drain

    master_fd, slave_fd = pty.openpty()
    tty.setraw(slave_fd)
    bus = can.Bus(
        interface='slcan', channel=os.ttyname(slave_fd), bitrate=1_000_000, sleep_after_open=0
    )
    if wrap:
        tolerate_interrupted_drain(bus)
    got, done = bytearray(), threading.Event()

    def far_end():
        while not done.is_set():
            try:
                got.extend(os.read(master_fd, 65536))
            except OSError:
                return

    reader = threading.Thread(target=far_end, daemon=True)
    reader.start()
    old = signal.signal(signal.SIGUSR1, lambda *a: None)
    storm = subprocess.Popen(
        [
            sys.executable,
            '-c',
            f'import os, signal\nwhile True:\n    os.kill({os.getpid()}, signal.SIGUSR1)',
        ]
    )
    errors = []
    try:
        time.sleep(0.2)
        for _ in range(n):
            try:
                bus.send(can.Message(arbitration_id=0x80, data=b'', is_extended_id=False))
            except can.CanOperationError as exc:
                errors.append(exc)
    finally:
        storm.kill()
        storm.wait(10)
        signal.signal(signal.SIGUSR1, old)
        # the far end reads until every frame written has arrived (bounded: a loaded host
        # may take longer than any fixed pause to schedule the reader)
        deadline = time.monotonic() + 10.0
        while got.count(b't0800\r') < n and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.1)  # and a little longer, so a frame sent twice would be seen too
        done.set()
        bus.shutdown()
        os.close(master_fd)
        reader.join(5)
    return errors, got.count(b't0800\r')


def test_a_signal_during_the_serial_drain_neither_fails_nor_repeats_a_frame():
    """The kernel answers tcdrain with EINTR whenever a signal is pending (SA_RESTART does not
    help), so a Ctrl-C could fail the cycle that is sending and skip the drives' orderly
    disable (seen in CI: 'Could not write to serial device' at SIGINT). The frame was
    written before the drain: counted as sent, never sent twice (a second SYNC)."""
    n = 20000
    for _ in range(3):  # a loaded host may schedule the storm too rarely to interrupt a drain
        raw_errors, raw_seen = _slcan_frames_under_a_signal_storm(n, wrap=False)
        if raw_errors:
            break
    # the storm provokes the failure on a bare bus (else this test would show nothing) ...
    assert raw_errors, 'no interrupted drain under the signal storm: nothing was exercised'
    assert raw_seen == n  # ... and every failed send had written its frame
    errors, seen = _slcan_frames_under_a_signal_storm(n, wrap=True)
    assert not errors, errors[:3]
    assert seen == n


def test_change_priority_reports_what_it_did():
    # in a child process: a nice value, once raised, cannot be lowered without permission
    code = (
        'import os; from soft_gripper.drives.host import change_priority as c; '
        'n = os.getpriority(os.PRIO_PROCESS, 0); print(c(0)); print(c(1)); '
        'assert os.getpriority(os.PRIO_PROCESS, 0) == n + 1'
    )
    out = subprocess.run(
        [sys.executable, '-c', code], capture_output=True, text=True, timeout=60, check=True
    ).stdout.splitlines()
    assert out[0].startswith('priority unchanged (nice '), out
    assert re.fullmatch(r'priority changed \(nice (-?\d+) -> (-?\d+)\)', out[1]), out
