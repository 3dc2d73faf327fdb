#!/usr/bin/env python3
"""Closed-loop rate of the node suite, written to ``docs/performance.md``.

Starts the real executables as separate processes on an isolated ROS domain
(localhost discovery), holds the grasp ``(6°, 6°)`` (the simulator's default
held start) and reads the nodes' own statistics from ``/diagnostics`` (one
window a second). In one run:

* ``lockstep`` (synchronous, uncapped): control cycles per wall second, sim +
  PID and sim + PID + predictor, on the EventsExecutor (the default) and on
  the SingleThreadedExecutor (``SOFT_GRIPPER_EXECUTOR=single``);
* ``synchronous`` at 1 kHz (real-time factor 1) with every node and the bag
  recorder: the achieved real-time factor, idle and with two CPU-bound
  processes loading the machine (faults reported);
* ``free_run`` at 1 kHz, sim + PID: tick jitter (|interval − 1 ms|: median,
  99th percentile, max), overruns, real-time factor;
* the delay margin: the largest ``transport_delay_periods`` with which Table II
  runs without a fault, over ROS and offline (``sampled_loop``);
* a per-cycle breakdown: model step, state publication, wait for the answer
  (simulator), the PID's callback, the predictor's solve; and the cost of one
  publish by the number of matched reader processes.

Usage::

    .venv/bin/python bench/loop_rate.py [--seconds 10] [--output docs/performance.md]
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as _dt
import math
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'test'))

from ros_harness import isolated_ros  # noqa: E402

#: Where the sections of other benches begin (kept when this file is rewritten).
KEEP_MARK = '<!-- cia402_rate -->'
WATCHDOGS = ['-p', 'torque_timeout_s:=2.0', '-p', 'answer_timeout_s:=2.0']
PID_ARGS = ['--ros-args', '-p', 'joint_state_timeout_s:=2.0']


def _machine() -> str:
    cpu = 'unknown CPU'
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                cpu = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    from importlib.metadata import version

    return (
        f'{cpu}, {os.cpu_count()} logical CPUs, {platform.system()} {platform.release()}, '
        f'Python {platform.python_version()}, rclpy {version("ros-jazzy-rclpy")} '
        f'(PyPI wheels, rmw_fastrtps_cpp)'
    )


def _load() -> str:
    try:
        return '%.2f' % os.getloadavg()[0]
    except OSError:
        return 'n/a'


def _burners(n=2):
    code = 'while True:\n    sum(i * i for i in range(1000))\n'
    return [subprocess.Popen([sys.executable, '-c', code]) for _ in range(n)]


def _run(
    log_dir: Path,
    seconds: float,
    *,
    pacing: str,
    predictor=False,
    recorder=False,
    sequencer=False,
    executor='events',
    load=False,
    delay=0,
    hold_s=None,
    composed=False,
):
    """One bring-up; returns {node name: [diagnostic values per window]} and the sim's log.

    ``composed``: the simulator, the PID and the predictor in one process and one executor
    (``python -m soft_gripper.nodes.composed``) instead of three processes.
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Float64MultiArray

    from soft_gripper.nodes.messages import diagnostic_values

    env_exec = {'SOFT_GRIPPER_EXECUTOR': executor}
    burners = _burners() if load else []
    tag = f'{pacing}-{predictor:d}{recorder:d}-{executor}-{load:d}-{delay}-{composed:d}'
    try:
        with isolated_ros(log_dir / tag, 'loop_rate_bench') as (procs, node):
            sim_args = [
                '--ros-args',
                '-p',
                f'pacing:={pacing}',
                '-p',
                f'transport_delay_periods:={delay}',
                *WATCHDOGS,
            ]
            if composed:
                sim = procs.start_command(
                    [sys.executable, '-m', 'soft_gripper.nodes.composed', *sim_args, *PID_ARGS[1:]],
                    name='composed',
                    env_extra=env_exec,
                )
                procs.wait_for_log(sim, r'pose_predictor: ready', timeout=120)
            else:
                sim = procs.start('gripper_sim', *sim_args, env_extra=env_exec)
                procs.start('pid_controller', *PID_ARGS, env_extra=env_exec)
                if predictor:
                    procs.start('pose_predictor', env_extra=env_exec)
            if recorder:
                procs.start(
                    'bag_recorder', '--ros-args', '-p', f'output:={log_dir / (tag + "-bag")}'
                )
            procs.wait_for_log(sim, r'\]: gripper_sim: ', timeout=120)
            diags = node.subscribe('/diagnostics', DiagnosticArray)
            if sequencer:
                seq_args = ['--ros-args'] + (['-p', f'hold_s:={hold_s}'] if hold_s else [])
                seq = procs.start('grasp_sequencer', *seq_args, env_extra=env_exec)
                node.wait_for(
                    lambda: not seq.running() or 'left its validity' in sim.output(),
                    timeout=600,
                    what='the sequence',
                )
                node.spin_for(1.2)
            else:
                pub = node.publisher('/pid_controller/reference', Float64MultiArray)
                node.wait_for_subscribers(pub, 1)
                node.wait_for(
                    lambda: (
                        [
                            d
                            for d in diags
                            if d.status[0].name.startswith('gripper_sim')
                            and float(diagnostic_values(d).get('steps', '0')) > 0
                        ]
                        or pub.publish(Float64MultiArray(data=[math.radians(6.0)] * 2))
                    ),
                    timeout=60,
                    what='the loop to start',
                )
                node.spin_for(2.0)  # start-up transients
                diags.clear()
                node.spin_for(seconds)
            out = {}
            for d in diags:
                out.setdefault(d.status[0].hardware_id, []).append(diagnostic_values(d))
            return out, sim.output()
    finally:
        for b in burners:
            b.kill()
            b.wait()


def _f(rows, key):
    return [float(r[key]) for r in rows if key in r]


def _stat(v, fmt='{:.0f}'):
    if not v:
        return 'n/a'
    v = sorted(v)
    med = v[len(v) // 2]
    return f'{fmt.format(med)} ({fmt.format(v[0])}–{fmt.format(v[-1])})'


def _sim_rows(out):
    return [r for r in out.get('gripper_sim', []) if float(r.get('steps', 0)) > 0]


def _faults(out):
    return sorted({r.get('faulted', '') for r in out.get('gripper_sim', [])} - {''})


def _offline_margin(max_k=10):
    from soft_gripper.core.hardware import SimulatedGripper, sampled_loop
    from soft_gripper.core.params import PidGains
    from soft_gripper.core.pid import Pid
    from soft_gripper.io.scene_files import load_scene

    scene = load_scene('table2')
    g = dataclasses.replace(scene.gripper, I_f=scene.gripper.I_f + 0.05)
    scene = dataclasses.replace(
        scene, gripper=g, initial_grasp=(math.radians(6.0), math.radians(6.0))
    )
    refs = [(float(t), mo.theta_d) for t, mo in zip(scene.motion_starts(), scene.motions)]
    ok = -1
    for k in range(max_k + 1):
        *_, fault = sampled_loop(
            SimulatedGripper(scene),
            Pid(PidGains(u_clamp=500.0, antiwindup=True)),
            refs,
            scene.duration_s,
            delay_periods=k,
        )
        if fault is not None:
            return ok, k, fault
        ok = k
    return ok, None, None


#: A subscriber process for :func:`_publish_cost`: one raw /joint_states reader, as
#: reliable as the PID's, that does nothing with what it takes.
_READER = """
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node('publish_cost_reader')
node.create_subscription(JointState, '/publish_cost/joint_states', lambda data: None,
                         QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE), raw=True)
print('reader up', flush=True)
try:
    rclpy.spin(node)
except BaseException:
    pass
"""


def _publish_cost(readers=(0, 1, 2, 3), n=2000, gap_s=5e-4):
    """Wall time of one ``publish`` of the simulator's JointState, by matched reader processes.

    Returns ``{k: (median µs, mean µs)}``. rmw_fastrtps publishes synchronously: the
    publishing thread hands the sample to every matched reader itself, so the cost grows
    with the readers (the PID, the predictor, a recorder); this is the bulk of the
    simulator's "build + publish" line above.
    """
    import time

    from sensor_msgs.msg import JointState

    out = {}
    with isolated_ros(Path(tempfile.mkdtemp(prefix='publish_cost_')), 'publish_cost_bench') as (
        procs,
        node,
    ):
        pub = node.node.create_publisher(JointState, '/publish_cost/joint_states', 1000)
        js = JointState(
            name=['right_finger_joint', 'left_finger_joint'],
            position=[0.1, 0.2],
            velocity=[0.0, 0.0],
            effort=[1.0, 2.0],
        )
        started = 0
        for k in readers:
            while started < k:
                p = procs.start_command([sys.executable, '-c', _READER], name='reader')
                procs.wait_for_log(p, r'reader up', timeout=60)
                started += 1
            node.wait_for(
                lambda: pub.get_subscription_count() >= k, timeout=60, what=f'{k} matched readers'
            )
            node.spin_for(0.5)
            v = []
            for _ in range(n):
                t0 = time.perf_counter()
                pub.publish(js)
                v.append(time.perf_counter() - t0)
                time.sleep(gap_s)
            v.sort()
            out[k] = (v[n // 2] * 1e6, sum(v) / n * 1e6)
    return out


def performance_arguments(doc: str, script: str, seconds_help: str, argv=None):
    """``--seconds`` and ``--output`` (docs/performance.md by default) of a bench that writes
    a section of docs/performance.md: the parsed arguments and the command that ran it."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=10.0, help=seconds_help)
    ap.add_argument('--output', default=str(ROOT / 'docs' / 'performance.md'))
    args = ap.parse_args(argv)
    command = f'python bench/{script} ' + ' '.join(argv if argv is not None else sys.argv[1:])
    return args, command


def main(argv=None) -> int:
    args, command = performance_arguments(__doc__, 'loop_rate.py', 'measured time per case', argv)
    log_dir = Path(tempfile.mkdtemp(prefix='loop_rate_'))
    machine, load0 = _machine(), _load()
    S = args.seconds

    def case(name, **kw):
        print(f'{name} ...', flush=True)
        out, log = _run(log_dir, S, **kw)
        print(
            f'  sim: {_stat(_f(_sim_rows(out), "steps_per_s"))} steps/s; faults {_faults(out)}',
            flush=True,
        )
        return out, log

    lock = {
        (p, ex): case(
            f'lockstep predictor={p} executor={ex}', pacing='lockstep', predictor=p, executor=ex
        )[0]
        for ex in ('events', 'single')
        for p in (False, True)
    }
    composed_lock, _ = case(
        'lockstep, sim + PID + predictor composed in one process',
        pacing='lockstep',
        predictor=True,
        composed=True,
    )
    sync_idle, _ = case(
        'synchronous 1 kHz, all nodes + recorder, no added load',
        pacing='synchronous',
        predictor=True,
        recorder=True,
    )
    sync_load, _ = case(
        'synchronous 1 kHz, all nodes + recorder, 2 CPU burners',
        pacing='synchronous',
        predictor=True,
        recorder=True,
        load=True,
    )
    seq_load, seq_log = case(
        'synchronous Table II with the sequencer, 2 CPU burners',
        pacing='synchronous',
        predictor=True,
        sequencer=True,
        load=True,
    )
    free, _ = case('free_run 1 kHz, sim + PID', pacing='free_run')
    print('publish cost by matched readers ...', flush=True)
    pcost = _publish_cost()
    print('  ' + ', '.join(f'{k}: {m:.0f} µs' for k, (m, _) in pcost.items()), flush=True)
    ok_off, bad_off, fault_off = _offline_margin()
    margin = {}
    for k in sorted({max(ok_off, 0), ok_off + 1}):
        out, log = _run(log_dir, S, pacing='lockstep', sequencer=True, delay=k, hold_s=None)
        margin[k] = _faults(out) or (['left its validity'] if 'left its validity' in log else [])
        print(f'delay {k}: faults {margin[k]}', flush=True)

    def rate_row(label, out):
        rows = _sim_rows(out)
        return f'| {label} | {_stat(_f(rows, "steps_per_s"))} |'

    def rt_table(out):
        rows = _sim_rows(out)
        over, win = _f(rows, 'overruns_window'), _f(rows, 'window_s')
        return [
            '| quantity | median over windows (min–max) |',
            '|---|---|',
            f"| real-time factor | {_stat(_f(rows, 'real_time_factor'), '{:.3f}')} |",
            f'| overruns per second | {_stat([o / w for o, w in zip(over, win)])} |',
            f"| tick jitter, median | {_stat(_f(rows, 'jitter_p50_us'))} µs |",
            f"| tick jitter, 99th percentile | {_stat(_f(rows, 'jitter_p99_us'))} µs |",
            f"| tick jitter, max | {_stat(_f(rows, 'jitter_max_us'))} µs |",
            '',
        ]

    def breakdown(out):
        sim = _sim_rows(out)
        pid = [r for r in out.get('pid_controller', []) if float(r.get('callbacks_window', 0))]
        pred = [r for r in out.get('pose_predictor', []) if float(r.get('solves_window', 0))]
        return [
            '| per cycle | mean µs (median over windows, min–max) |',
            '|---|---|',
            f"| gripper_sim: model step | {_stat(_f(sim, 'step_mean_us'))} |",
            f"| gripper_sim: build + publish /clock, /joint_states, pose (+ wrenches, markers "
            f"at their rates) | {_stat(_f(sim, 'publish_mean_us'))} |",
            f"| gripper_sim: wait for the answer (transport both ways + executors + PID) | "
            f"{_stat(_f(sim, 'answer_wait_mean_us'))} |",
            f"| pid_controller: its callback (decode, law, publish) | "
            f"{_stat(_f(pid, 'callback_mean_us'))} |",
            f"| pose_predictor: one solve (at its own {100} Hz, off the loop) | "
            f"{_stat(_f(pred, 'solve_mean_us'))} |",
            '',
        ]

    e2 = _stat(_f(_sim_rows(lock[(False, 'events')]), 'steps_per_s'))
    e3 = _stat(_f(_sim_rows(lock[(True, 'events')]), 'steps_per_s'))
    rtf_idle = _stat(_f(_sim_rows(sync_idle), 'real_time_factor'), '{:.3f}')
    rtf_load = _stat(_f(_sim_rows(sync_load), 'real_time_factor'), '{:.3f}')
    rtf_seq = _stat(_f(_sim_rows(seq_load), 'real_time_factor'), '{:.3f}')
    lines = [
        '# Closed-loop performance of the node suite',
        '',
        f'Produced by `{command.strip()}` on {_dt.date.today().isoformat()}, in one run.',
        '',
        f'Machine: {machine}; load average at start {load0}, at the end {_load()} (the',
        'machine is shared with other work; the figures are what this load allowed).',
        '',
        'Setup: `gripper_sim` (Table II scene, rosenbrock_w2 integrator, 1 ms period, held start at',
        "(6°, 6°)), `pid_controller` (the paper's gains) and, where stated, `pose_predictor`,",
        '`bag_recorder` and `grasp_sequencer`, each a separate process on an isolated ROS domain',
        "with localhost discovery. Figures are the nodes' own statistics from `/diagnostics`,",
        f'one window per wall second, {S:g} s per case after 2 s of warm-up (watchdogs widened',
        'to 2 s so that a stall counts as an overrun or a slower window, not a stale stream).',
        '',
        '## Targets',
        '',
        '| target | measured | met |',
        '|---|---|---|',
        f'| lockstep sim + PID ≥ 2,000 cycles/s | {e2} | '
        f'{"yes" if _med(lock[(False, "events")]) >= 2000 else "no"} |',
        f'| lockstep sim + PID + predictor ≥ 1,500 cycles/s | {e3} | '
        f'{"yes" if _med(lock[(True, "events")]) >= 1500 else "no"} |',
        f'| synchronous 1 kHz, every node + recorder, no load added (target idle): real-time factor ≥ 0.99 | '
        f'{rtf_idle} | {"yes" if _med(sync_idle, "real_time_factor") >= 0.99 else "no"} |',
        f'| the same under two CPU-bound processes: no fault | factor {rtf_load}; faults: '
        f'{_faults(sync_load) or "none"} | {"yes" if not _faults(sync_load) else "no"} |',
        f'| Table II through the sequencer under two CPU-bound processes: no fault | factor '
        f'{rtf_seq}; faults: {_faults(seq_load) or "none"} | '
        f'{"yes" if not _faults(seq_load) else "no"} |',
        '',
        '## Lockstep: control cycles per wall second, by executor',
        '',
        'One cycle: `/clock` + `/joint_states` (+ pose) published → the PID answers on',
        '`/effort_controller/commands` → one 1 ms period integrated.',
        '',
        '| processes, executor | cycles per wall second, median (min–max) |',
        '|---|---|',
        rate_row('sim + PID, EventsExecutor (default)', lock[(False, 'events')]),
        rate_row('sim + PID + predictor, EventsExecutor', lock[(True, 'events')]),
        rate_row('sim + PID, SingleThreadedExecutor', lock[(False, 'single')]),
        rate_row('sim + PID + predictor, SingleThreadedExecutor', lock[(True, 'single')]),
        rate_row(
            'sim + PID + predictor composed in one process '
            '(`python -m soft_gripper.nodes.composed`), EventsExecutor',
            composed_lock,
        ),
        '',
        'Composition (one process, one executor; Fast DDS delivers between the endpoints of one',
        'process without its transports) is the route to the highest rate;',
        'the separate processes are the contract\'s default and what the targets are set for.',
        '',
        'Per-cycle breakdown (lockstep, sim + PID + predictor, EventsExecutor):',
        '',
        *breakdown(lock[(True, 'events')]),
        'Where the publish time goes: one `publish` of the simulator\'s JointState from this',
        'process, by the number of matched reader processes (reliable, raw takes that do',
        'nothing; 2,000 publishes 0.5 ms apart):',
        '',
        '| matched readers | median µs | mean µs |',
        '|---|---|---|',
        *[f'| {k} | {med:.0f} | {mean:.0f} |' for k, (med, mean) in pcost.items()],
        '',
        'rmw_fastrtps publishes synchronously: the publishing thread delivers to each matched',
        'reader itself, so every reader of `/joint_states` (the PID, the predictor, a recorder)',
        'costs the simulator a share of each cycle. This, not the model step, bounds the',
        'lockstep rate, and it is why the predictor lowers the rate it observes although it',
        'never wakes for a sample it does not take.',
        '',
        '## Synchronous at 1 kHz (real-time factor 1) with every node and the recorder',
        '',
        '| case | achieved real-time factor, median (min–max) | faults |',
        '|---|---|---|',
        f'| no load added by the bench | {rtf_idle} | {_faults(sync_idle) or "none"} |',
        f'| two CPU-bound processes beside it | {rtf_load} | {_faults(sync_load) or "none"} |',
        f'| Table II played by the sequencer, two CPU-bound processes | {rtf_seq} | '
        f'{_faults(seq_load) or "none"} |',
        '',
        'A loaded host lowers the achieved factor (simulated time runs slower than the wall);',
        'the physics sees exactly one period per answered state whatever the host does.',
        '',
        '## free_run at 1 kHz, sim + PID',
        '',
        *rt_table(free),
        'An overrun is a tick that starts more than half a period late or takes longer than a',
        'period. In free_run a late answer is a real transport delay of the torque.',
        '',
        '## Delay margin',
        '',
        'Table II (from the held start at (6°, 6°)) with every torque applied k periods late',
        '(`transport_delay_periods`, lockstep pacing, so the delay is exactly k):',
        '',
        f'- offline (`core.hardware.sampled_loop`): holds up to k = {ok_off}; '
        f'k = {bad_off} faults: {fault_off}',
        *[
            f'- over ROS, k = {k}: {"no fault" if not f else "fault: " + f[0]}'
            for k, f in sorted(margin.items())
        ],
        '',
        f'So the loop (actuator inertia 0.05 kg·m², the paper\'s gains) tolerates {ok_off} '
        'periods of delay; `free_run` on a host that answers later than that can fault, the',
        'synchronous modes cannot.',
        '',
    ]
    out = Path(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    # keep the sections other benches write between their markers (bench/cia402_rate.py)
    old = out.read_text() if out.exists() else ''
    kept = old[old.index(KEEP_MARK) :] if KEEP_MARK in old else ''
    out.write_text('\n'.join(lines) + ('\n' + kept if kept else ''))
    print(f'wrote {out}')
    return 0


def _med(out, key='steps_per_s'):
    v = sorted(_f(_sim_rows(out), key))
    return v[len(v) // 2] if v else 0.0


if __name__ == '__main__':
    raise SystemExit(main())
