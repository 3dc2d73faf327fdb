#!/usr/bin/env python3
"""Loop rate of ``cia402_driver`` at 1 kHz over the emulated CAN bus, for ``docs/performance.md``.

Two cases, each against the CiA 402 drive emulator (``tools/cia402_emulator.py``,
two drives):

* ``in-process``: :class:`~soft_gripper.drives.canopen_master.Cia402Master` and
  the emulator in one Python process on python-can's ``virtual`` bus, paced by
  a sleep to the next 1 ms deadline. Per cycle: RPDO to each drive + SYNC, then
  the wait for both drives' TPDOs (the protocol cost alone, no ROS).
* ``node``: the ``cia402_driver`` executable at ``state_rate_hz:=1000``, the
  emulator as a separate process behind an SLCAN pseudo-terminal, and
  ``pid_controller`` holding (6°, 6°): the driver's own ``/diagnostics``
  windows (one a second); then the same at 200 Hz, the rate the tests use.

Cold = the first second of a fresh process; warm = the seconds after it.
The section it writes is appended to (or replaced at the end of)
``docs/performance.md`` between ``<!-- cia402_rate -->`` markers.

Usage::

    .venv/bin/python bench/cia402_rate.py [--seconds 10] [--output docs/performance.md]
"""

from __future__ import annotations

import datetime as _dt
import math
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'test'))
sys.path.insert(0, str(ROOT / 'test' / 'nodes'))
sys.path.insert(0, str(ROOT / 'tools'))
sys.path.insert(0, str(ROOT / 'bench'))

from loop_rate import _machine, performance_arguments  # noqa: E402

MARK = '<!-- cia402_rate -->'
PERIOD_S = 1e-3


def _in_process(seconds: float) -> dict:
    """Fresh interpreter: per-second windows of achieved rate and cycle cost."""
    code = f"""
import json, sys, time, can
sys.path[:0] = {[str(ROOT), str(ROOT / 'tools')]!r}
from cia402_emulator import DriveEmulator
from soft_gripper.drives import cia402 as c
from soft_gripper.drives.canopen_master import Cia402Master
cfg = c.load_drive_config('emulated')
emu = DriveEmulator(cfg, can.Bus(interface='virtual', channel='b'), log=lambda s: None)
m = Cia402Master(cfg, {PERIOD_S}, bus=can.Bus(interface='virtual', channel='b'),
                 log=lambda s: None)
m.start()
windows, t_next = [], time.perf_counter()
for w in range({int(seconds) + 1}):
    start, cycles, costs, late, answered = time.perf_counter(), 0, [], 0, 0
    while time.perf_counter() - start < 1.0:
        t0 = time.perf_counter()
        m.cycle([0.0, 0.0])
        answered += m.wait_for_answers({0.8 * PERIOD_S})
        costs.append(time.perf_counter() - t0)
        cycles += 1
        t_next += {PERIOD_S}
        pause = t_next - time.perf_counter()
        if pause > 0:
            time.sleep(pause)
        else:
            late += 1
            t_next = time.perf_counter()
    costs.sort()
    windows.append(dict(rate=cycles / (time.perf_counter() - start),
                        cost_p50_us=costs[len(costs) // 2] * 1e6,
                        cost_p99_us=costs[int(0.99 * len(costs))] * 1e6,
                        late=late, answered=answered / cycles))
m.shutdown(); emu.close()
print(json.dumps(windows))
"""
    out = subprocess.run(
        [sys.executable, '-c', code], capture_output=True, text=True, timeout=seconds + 120
    )
    if out.returncode != 0:
        raise RuntimeError(out.stderr)
    import json

    rows = json.loads(out.stdout.strip().splitlines()[-1])
    return {'cold': rows[:1], 'warm': rows[1:]}


def _node(seconds: float, log_dir: Path, rate_hz: float = 1000.0) -> dict:
    from cia402_helpers import start_driver, start_emulator
    from diagnostic_msgs.msg import DiagnosticArray
    from ros_harness import isolated_ros
    from std_msgs.msg import Float64MultiArray

    from soft_gripper.nodes.messages import diagnostic_values

    with isolated_ros(log_dir / f'node-{rate_hz:g}', 'cia402_rate_bench') as (procs, node):
        diags = node.subscribe('/diagnostics', DiagnosticArray)
        emu, pty = start_emulator(procs)
        start_driver(procs, pty, rate_hz=rate_hz, torque_timeout_s=2.0)
        procs.start('pid_controller', '--ros-args', '-p', 'joint_state_timeout_s:=2.0')
        pub = node.publisher('/pid_controller/reference', Float64MultiArray)
        node.wait_for_subscribers(pub, 1)
        node.node.create_timer(
            0.2, lambda: pub.publish(Float64MultiArray(data=[math.radians(6.0)] * 2))
        )
        node.spin_for(seconds + 1.0)
        rows = [
            diagnostic_values(d)
            for d in diags
            if d.status and d.status[0].hardware_id == 'cia402_driver'
        ]
        return {
            'cold': rows[:1],
            'warm': rows[1:],
            'faults': sorted({r.get('fault', '') for r in rows} - {''}),
        }


def _stat(values, fmt='{:.0f}'):
    if not values:
        return 'n/a'
    mean = sum(values) / len(values)
    return (
        fmt.format(mean) + f' (min {fmt.format(min(values))}, max {fmt.format(max(values))})'
        if len(values) > 1
        else fmt.format(mean)
    )


def _table(case: dict, spec) -> list:
    """Markdown rows ``quantity | cold | warm`` of ``case`` for ``(key, label, unit)``."""

    def f(rows, key):
        return [float(r[key]) for r in rows if key in r]

    out = ['| quantity | cold | warm |', '|---|---|---|']
    for key, label, unit in spec:
        out.append(
            f"| {label} | {_stat(f(case['cold'], key))}{unit} | "
            f"{_stat(f(case['warm'], key))}{unit} |"
        )
    return out


def main(argv=None) -> int:
    args, command = performance_arguments(__doc__, 'cia402_rate.py', 'warm seconds per case', argv)
    machine = _machine()
    ip = _in_process(args.seconds)
    print('in-process', ip, flush=True)
    log_dir = Path(tempfile.mkdtemp(prefix='cia402_rate_'))
    nd = _node(args.seconds, log_dir)
    print('node', nd, flush=True)
    nd200 = _node(args.seconds, log_dir, 200.0)
    print('node 200 Hz', nd200, flush=True)

    lines = [
        MARK,
        '## cia402_driver at 1 kHz over the emulated CAN bus',
        '',
        f'Produced by `{command.strip()}` on {_dt.date.today().isoformat()}.',
        '',
        f'Machine: {machine}.',
        '',
        'Two emulated CiA 402 drives (`tools/cia402_emulator.py`); per cycle one RPDO '
        '(controlword + target torque) per drive, one SYNC, and two TPDOs per drive back '
        '(7 CAN frames, ~0.75 Mbit/s of a 1 Mbit/s bus at 1 kHz). Cold = the first second '
        'of a fresh process, warm = the seconds after it (mean, min and max over '
        'one-second windows).',
        '',
        '### In-process (master + emulator, python-can `virtual` bus, no ROS)',
        '',
    ]
    ip['cold'] = [dict(r, answered_pct=100 * r['answered']) for r in ip['cold']]
    ip['warm'] = [dict(r, answered_pct=100 * r['answered']) for r in ip['warm']]
    lines += _table(
        ip,
        (
            ('rate', 'cycles per second (target 1000)', ''),
            ('cost_p50_us', 'cycle cost (RPDOs + SYNC + wait for TPDOs), median', ' µs'),
            ('cost_p99_us', 'cycle cost, 99th percentile', ' µs'),
            ('answered_pct', 'cycles answered within 0.8 ms', ' %'),
        ),
    )
    lines += [
        '',
        '### The node (`cia402_driver`, emulator behind an SLCAN pty, '
        '`pid_controller` holding 6°, 6°)',
        '',
    ]
    lines += _table(
        nd,
        (
            ('cycles_per_s', 'cycles per second (target 1000)', ''),
            ('overruns_window', 'overruns per window', ''),
            ('jitter_p50_us', 'tick jitter, median', ' µs'),
            ('jitter_p99_us', 'tick jitter, 99th percentile', ' µs'),
            ('jitter_max_us', 'tick jitter, max', ' µs'),
            ('tick_mean_us', 'tick cost (mean)', ' µs'),
        ),
    )
    lines += ['', 'The same node at the 200 Hz the tests use (`state_rate_hz:=200.0`):', '']
    lines += _table(
        nd200,
        (
            ('cycles_per_s', 'cycles per second (target 200)', ''),
            ('overruns_window', 'overruns per window', ''),
            ('jitter_p99_us', 'tick jitter, 99th percentile', ' µs'),
            ('tick_mean_us', 'tick cost (mean)', ' µs'),
        ),
    )
    nd['faults'] = nd['faults'] + nd200['faults']
    lines += [
        '',
        'Faults during the runs: ' + ('; '.join(nd['faults']) if nd['faults'] else 'none') + '.',
        '',
        'Reading: in-process, the CANopen protocol (canopen + python-can) fits in a 1 ms '
        'period, most of a cycle being the wait for the emulated drives\' answers. As a node '
        'behind the SLCAN pty, 1 kHz is not sustained on this machine: the rclpy executor, '
        'python-can\'s byte-by-byte reading of the serial port and three processes on two '
        'shared cores take more than the period; where the drives\' answers fall behind the '
        'SYNCs, the driver\'s lag check stops the drives (faults above) rather than steer on '
        'stale positions. At 200 Hz, the rate of the tests and the default, the loop holds '
        'its rate. A SocketCAN adapter (framing in the kernel) removes the serial part; this '
        'machine has none to measure.',
        MARK,
    ]
    section = '\n'.join(lines) + '\n'
    out = Path(args.output)
    text = out.read_text() if out.exists() else ''
    if MARK in text:
        text = text[: text.index(MARK)].rstrip('\n') + '\n\n'
    else:
        text = text.rstrip('\n') + '\n\n'
    out.write_text(text + section)
    print(section)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
