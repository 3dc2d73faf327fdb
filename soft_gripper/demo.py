"""``soft-gripper demo``: Table II in simulated time, with every node a process of its own.

Starts ``gripper_sim`` (synchronous pacing at real-time factor 1),
``pid_controller``, ``pose_predictor`` and
``grasp_sequencer`` as separate processes on an isolated ROS domain (a free
``ROS_DOMAIN_ID`` leased with a file lock, discovery restricted to this
machine), all on simulated time, watches ``/joint_states``,
``/object_pose/simulated`` and ``/object_pose/predicted`` from a node of its
own, and prints one row per motion: desired vs reached joint angles (deg),
simulated vs predicted object pose (x, y in mm, θ in deg) and their difference.

Every process is ended on exit, on Ctrl-C and on SIGTERM (SIGINT to its
process group, then SIGTERM, then SIGKILL, each after a bounded wait), and the
whole run is bounded by ``--timeout``.

``--record DIR`` also starts ``bag_recorder --ros-args -p output:=DIR``.

Exit codes: 0 the sequence was played; 1 a node failed or the timeout
expired (the logs' tails are printed); 2 bad usage (e.g. a missing
executable).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Dict, List, Optional

from .domains import allocate_domain_id  # the test harness's leases: never a shared domain

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2

_MOTION_RE = re.compile(
    r'^motion (\d+)/(\d+) start t=([-0-9.e+]+) s reference_deg (\S+) (\S+)$', re.MULTILINE
)
_NODES = ('gripper_sim', 'pid_controller', 'pose_predictor', 'grasp_sequencer')


# --------------------------------------------------------------------------- plumbing


def find_executable(name: str) -> Optional[str]:
    """The node's console script: next to this Python first, then on PATH."""
    here = Path(sys.executable).parent / name
    if here.exists():
        return str(here)
    return shutil.which(name)


class _Proc:
    def __init__(self, name: str, argv: List[str], env: Dict[str, str], log_dir: Path):
        self.name = name
        self.out = log_dir / f'{name}.log'
        with open(self.out, 'wb') as f:
            self.popen = subprocess.Popen(
                argv,
                stdin=subprocess.DEVNULL,
                stdout=f,
                stderr=subprocess.STDOUT,
                env=env,
                start_new_session=True,
            )

    def text(self) -> str:
        try:
            return self.out.read_text(errors='replace')
        except OSError:
            return ''

    def tail(self, n: int = 15) -> str:
        return '\n'.join(f'    {line}' for line in self.text().splitlines()[-n:])


def _wait_log(proc: _Proc, pattern: str, deadline: float) -> bool:
    rx = re.compile(pattern, re.MULTILINE)
    while time.monotonic() < deadline:
        if _INTERRUPTED.is_set():
            raise KeyboardInterrupt
        if rx.search(proc.text()):
            return True
        if proc.popen.poll() is not None:
            return bool(rx.search(proc.text()))
        time.sleep(0.05)
    return False


# --------------------------------------------------------------------------- analysis


def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def normal_forces(wrenches, sim_poses):
    """``{stamp: (λ1H, λ2H)}`` from the fingertip wrenches and the object's pose.

    The wrench of fingertip i on the object is Φᵢᴴ λᵢᴴ + Φᵢᴺ λᵢᴺ (pose rows); along the
    face normal e = (cos θ, sin θ) the tangential part vanishes, so
    λ1H = −F_right·e and λ2H = F_left·e (docs/model.md M3: C1H's pose row is (−e, ·), C2H's (e, ·)).
    """
    from .nodes.messages import pose_from_msg

    sims = {round(_stamp(x), 6): x for x in sim_poses}
    by_tip = [{round(_stamp(w), 6): w for w in ws} for ws in wrenches]
    out = {}
    for t in sorted(set(by_tip[0]) & set(by_tip[1]) & set(sims)):
        th = pose_from_msg(sims[t])[2]
        c, s_ = math.cos(th), math.sin(th)
        fr, fl = by_tip[0][t].wrench.force, by_tip[1][t].wrench.force
        out[t] = (-(fr.x * c + fr.y * s_), fl.x * c + fl.y * s_)
    return out


def analyse(seq_stdout: str, joint_states, sim_poses, pred_poses, hold_fraction=0.5, wrenches=None):
    """Per-motion rows from the sequencer's start lines and the recorded messages.

    The prediction is the latest one in the last ``hold_fraction`` of the motion (settled by
    then; the predictor runs at its own rate, so a short window can hold none on a busy host).
    ``wrenches`` (right, left lists of WrenchStamped, one per period) adds the tension
    check of docs/model.md §9 (:func:`soft_gripper.core.validity.tension_event`, default policy).
    """
    import numpy as np

    from .core.validity import TensionPolicy, tension_event
    from .nodes.messages import pose_from_msg

    lam = normal_forces(wrenches, sim_poses) if wrenches else {}
    lam_t = np.array(sorted(lam)) if lam else np.zeros(0)
    starts = [
        (int(m.group(1)), float(m.group(3)), (float(m.group(4)), float(m.group(5))))
        for m in _MOTION_RE.finditer(seq_stdout)
    ]
    js = sorted(((_stamp(x), x) for x in joint_states), key=lambda p: p[0])
    sims = {round(_stamp(x), 6): x for x in sim_poses}
    preds = sorted(((_stamp(x), x) for x in pred_poses), key=lambda p: p[0])
    rows = []
    for i, (k, t0, des) in enumerate(starts):
        t1 = starts[i + 1][1] if i + 1 < len(starts) else None
        if t1 is None:  # the last motion: same length as the one before (or 1 s)
            t1 = t0 + ((t0 - starts[i - 1][1]) if i else 1.0)
        row = {
            'motion': k,
            'start_s': t0,
            'end_s': t1,
            'desired_deg': list(des),
            'reached_deg': None,
            'settle_s': None,
            'simulated': None,
            'predicted': None,
            'difference': None,
            'tension': None,
        }
        if lam:
            ts = lam_t[(lam_t >= t0) & (lam_t < t1)]
            if ts.size:
                ev = tension_event(
                    ts,
                    [lam[t] for t in ts],
                    TensionPolicy(),
                    float(np.median(np.diff(lam_t))) if lam_t.size > 1 else 1e-3,
                )
                row['tension'] = (
                    None
                    if ev is None
                    else {
                        'fingertip': ev.fingertip,
                        'duration_s': ev.duration_s,
                        'min_normal_force_N': ev.min_force_N,
                    }
                )
        window = [(t, x) for t, x in js if t0 <= t < t1]
        if window:
            t_last, last = window[-1]
            row['reached_deg'] = [math.degrees(v) for v in last.position]
            bad = [
                t
                for t, x in window
                if max(abs(math.degrees(a) - d) for a, d in zip(x.position, des)) >= 2.0
            ]
            row['settle_s'] = (bad[-1] - t0) if bad else 0.0
            if bad and bad[-1] >= t_last:
                row['settle_s'] = None
            # the truth at the latest state of the motion for which it was received
            sim = next(
                (sims[round(t, 6)] for t, _ in reversed(window) if round(t, 6) in sims), None
            )
            if sim is not None:
                x, y, th = pose_from_msg(sim)
                row['simulated'] = [x * 1e3, y * 1e3, math.degrees(th)]
        cand = [(t, x) for t, x in preds if t1 - hold_fraction * (t1 - t0) <= t < t1]
        if cand:
            t_p, p = cand[-1]
            x, y, th = pose_from_msg(p)
            row['predicted'] = [x * 1e3, y * 1e3, math.degrees(th)]
            row['predicted_stamp_s'] = t_p
            sim = sims.get(round(t_p, 6))
            if sim is not None:
                sx, sy, sth = pose_from_msg(sim)
                row['difference'] = [(x - sx) * 1e3, (y - sy) * 1e3, math.degrees(th - sth)]
        rows.append(row)
    return rows


def _tension_text(t) -> str:
    if not t:
        return 'no'
    return (
        f"YES: {t['fingertip']} pulls, {t['min_normal_force_N']:.1f} N for "
        f"{t['duration_s'] * 1e3:.0f} ms"
    )


_ANGLES_RE = re.compile(r'\(([-0-9.]+), ([-0-9.]+)\) deg')


def _refusals(predictor_log: str) -> list:
    """``[(angles_deg, reason)]`` of the predictor's "no pose published" lines."""
    out = []
    for ln in predictor_log.splitlines():
        if 'no pose published: ' in ln:
            reason = ln.split('no pose published: ', 1)[1]
            found = _ANGLES_RE.findall(reason)
            if found:
                out.append(((float(found[-1][0]), float(found[-1][1])), reason))
    return out


def _refusal_for(refusals, reached_deg, tol_deg: float = 1.0):
    """The predictor's last refusal near the motion's reached angles, or None."""
    if not reached_deg:
        return None
    near = [
        r
        for a, r in refusals
        if abs(a[0] - reached_deg[0]) < tol_deg and abs(a[1] - reached_deg[1]) < tol_deg
    ]
    return near[-1] if near else None


def format_table(rows, predictor_log: str = '') -> str:
    def f3(v, w=8, p=3):
        return ' '.join(f'{x:>{w}.{p}f}' for x in v) if v is not None else f'{"—":>{w}}' * 1

    head = (
        f"{'motion':>6} | {'desired (deg)':>15} | {'reached (deg)':>17} | "
        f"{'simulated x, y (mm), θ (deg)':>29} | {'predicted x, y (mm), θ (deg)':>29} | "
        f"{'predicted − simulated':>29} | tension"
    )
    lines = [head, '-' * len(head)]
    why = None
    refusals = _refusals(predictor_log)
    for r in rows:
        if r['predicted']:
            pred = f3(r['predicted'], 9, 4)
        else:
            said = _refusal_for(refusals, r['reached_deg'])
            r['no_prediction'] = 'no stable grasp' if said else 'no prediction received'
            pred = f'{"none (no grasp, see below)" if said else "no prediction received":>29}'
        diff = f3(r['difference'], 9, 5) if r['difference'] else f'{"—":>29}'
        lines.append(
            f"{r['motion']:>6} | {f3(r['desired_deg'], 7, 2)} | "
            f"{f3(r['reached_deg'], 8, 3) if r['reached_deg'] else '—':>17} | "
            f"{f3(r['simulated'], 9, 4) if r['simulated'] else '—':>29} | "
            f"{pred} | {diff} | {_tension_text(r.get('tension'))}"
        )
        if not r['predicted'] and r['no_prediction'] == 'no stable grasp':
            why = r['motion']
    if any(not r['predicted'] and r['no_prediction'] != 'no stable grasp' for r in rows):
        lines.append('')
        lines.append(
            'no prediction received: the predictor published no pose in the '
            'motion\'s last part and gave no reason (was it running and ready?)'
        )
    if why is not None:
        row = next(r for r in rows if r['motion'] == why)
        reason = _refusal_for(refusals, row['reached_deg'])
        lines.append('')
        lines.append(
            f'motion {why}: the predictor published no pose in the motion\'s last part; '
            f'it said: {reason}'
        )
        lines.append(
            '(docs/model.md §8: beyond the fold of the branch of minima there is no stable '
            'static grasp for these joint angles; the simulated object creeps.)'
        )
    pulled = [r['motion'] for r in rows if r.get('tension')]
    if pulled:
        lines.append('')
        lines.append(
            f'tension in motion(s) {", ".join(map(str, pulled))}: a fingertip\'s normal '
            f'force was below -0.1 N for longer than 0.5 ms (the model pulls on the '
            f'object where a real fingertip would separate; docs/model.md §9)'
        )
    return '\n'.join(lines)


# --------------------------------------------------------------------------- the command


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``demo`` on an ``argparse`` subparsers object (used by ``soft-gripper``)."""
    p = subparsers.add_parser(
        'demo',
        help='play Table II with the node suite in simulated time and tabulate it',
        description=__doc__.split('\n\n')[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _arguments(p)
    p.set_defaults(func=run)
    return p


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('--record', metavar='DIR', help='also record a bag into DIR with bag_recorder')
    p.add_argument(
        '--timeout',
        type=float,
        default=300.0,
        help='bound on the whole run, wall seconds (default 300)',
    )
    p.add_argument(
        '--sequence', default='table2', help='sequence name or YAML file (default table2)'
    )
    p.add_argument(
        '--hold-s',
        type=float,
        default=0.0,
        help='override every motion\'s hold, s (default: as in the sequence)',
    )
    p.add_argument('--log-dir', help='keep the processes\' logs here (default: a temp dir)')
    p.add_argument('--json', metavar='FILE', help='also write the per-motion rows as JSON')


def run(args) -> int:
    """Run the demo; returns the exit code."""
    names = list(_NODES) + (['bag_recorder'] if args.record else [])
    exes = {n: find_executable(n) for n in names}
    missing = [n for n, e in exes.items() if e is None]
    if missing:
        hint = (
            ' (bag_recorder belongs to the bag-recording part of the package; is it installed?)'
            if 'bag_recorder' in missing
            else ''
        )
        print(
            f'soft-gripper demo: executable(s) not found: {", ".join(missing)}{hint}; '
            f"install the package (make venv, or pip install -e '.[ros]')",
            file=sys.stderr,
        )
        return EXIT_USAGE
    log_dir = Path(args.log_dir) if args.log_dir else Path(tempfile.mkdtemp(prefix='sg-demo-'))
    log_dir.mkdir(parents=True, exist_ok=True)
    lease = allocate_domain_id()
    domain = lease.domain_id
    env = {
        **os.environ,
        'ROS_DOMAIN_ID': str(domain),
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
        'ROS_STATIC_PEERS': '',
        'RCUTILS_COLORIZED_OUTPUT': '0',
        'RCUTILS_LOGGING_BUFFERED_STREAM': '0',
        'PYTHONUNBUFFERED': '1',
        'ROS_LOG_DIR': str(log_dir / 'ros_log'),
    }
    os.environ.update(
        {k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_STATIC_PEERS')}
    )
    procs: Dict[str, _Proc] = {}
    deadline = time.monotonic() + args.timeout
    _INTERRUPTED.clear()
    old_term = signal.signal(signal.SIGTERM, _raise_interrupt)
    old_int = signal.signal(signal.SIGINT, _raise_interrupt)
    observer = None
    try:
        print(
            f'soft-gripper demo: ROS domain {domain} (localhost only), logs in {log_dir}',
            flush=True,
        )
        observer = _Observer(domain)
        simtime = ['-p', 'use_sim_time:=true']
        if args.record:
            procs['bag_recorder'] = _Proc(
                'bag_recorder',
                [exes['bag_recorder'], '--ros-args', *simtime, '-p', f'output:={args.record}'],
                env,
                log_dir,
            )
        # synchronous at real-time factor 1 (the default): Table II takes its 8 s, the
        # predictor (at its own rate) and a recorder keep up; the paper's start
        procs['gripper_sim'] = _Proc(
            'gripper_sim',
            [
                exes['gripper_sim'],
                '--ros-args',
                '-p',
                'pacing:=synchronous',
                '-p',
                'initial_state:=scene',
                '-p',
                'wrench_rate_hz:=1000.0',
                *simtime,
            ],
            env,
            log_dir,
        )
        procs['pid_controller'] = _Proc(
            'pid_controller', [exes['pid_controller'], '--ros-args', *simtime], env, log_dir
        )
        procs['pose_predictor'] = _Proc(
            'pose_predictor', [exes['pose_predictor'], '--ros-args', *simtime], env, log_dir
        )
        # every node ready before the sequence plays: the predictor's line comes after
        # its first solve (compiled kernels loaded), so motion 1 is predicted too
        ready = {
            'gripper_sim': r'\]: gripper_sim: ',
            'pid_controller': r'\]: pid_controller: ',
            'pose_predictor': r'\]: pose_predictor: ready',
        }
        for n, pattern in ready.items():
            if not _wait_log(procs[n], pattern, min(deadline, time.monotonic() + 120)):
                return _fail(f'{n} did not become ready', procs)
        # and this process (the table's source) matched to every publisher it reads
        missing = observer.wait_matched(min(deadline, time.monotonic() + 60))
        if missing:
            return _fail(
                f'the demo found no publisher on {", ".join(missing)} '
                f'(ROS domain {domain}) within 60 s of the nodes being ready',
                procs,
            )
        if args.record and not _wait_log(
            procs['bag_recorder'],
            r'subscribed to /joint_states ',
            min(deadline, time.monotonic() + 60),
        ):
            return _fail('bag_recorder did not subscribe to /joint_states', procs)
        seq_args = ['--ros-args', *simtime, '-p', f'sequence:={args.sequence}']
        if args.hold_s:
            seq_args += ['-p', f'hold_s:={float(args.hold_s)}']
        procs['grasp_sequencer'] = seq = _Proc(
            'grasp_sequencer', [exes['grasp_sequencer'], *seq_args], env, log_dir
        )
        print('soft-gripper demo: nodes up; playing the sequence in simulated time ...', flush=True)
        while seq.popen.poll() is None:
            observer.spin(0.2)
            if _INTERRUPTED.is_set():  # in case a library swallowed the exception
                raise KeyboardInterrupt
            dead = [
                n for n, p in procs.items() if n != 'grasp_sequencer' and p.popen.poll() is not None
            ]
            if dead:
                return _fail(f'{", ".join(dead)} exited during the run', procs)
            if time.monotonic() > deadline:
                return _fail(f'timed out after {args.timeout:g} s', procs)
        observer.spin(0.5)
        if seq.popen.returncode != 0:
            return _fail(f'grasp_sequencer exited with {seq.popen.returncode}', procs)
        rows = analyse(
            seq.text(),
            observer.js,
            observer.sim,
            observer.pred,
            wrenches=(observer.wrench_r, observer.wrench_l),
        )
        print()
        print(format_table(rows, procs['pose_predictor'].text()))
        summary = [ln for ln in seq.text().splitlines() if ln.startswith('summary ')]
        print(
            f'\n{len(rows)} motions; joint states seen: {len(observer.js)}; '
            f'sequencer summary lines: {len(summary)}'
        )
        if args.json:
            Path(args.json).write_text(json.dumps({'domain': domain, 'rows': rows}, indent=2))
        if args.record:
            print(f'bag: {args.record}')
        return EXIT_OK
    except KeyboardInterrupt:
        print('\nsoft-gripper demo: interrupted; stopping the nodes', file=sys.stderr)
        return 130
    finally:
        _stop_all(list(procs.values()))
        if observer is not None:
            observer.close()
        signal.signal(signal.SIGTERM, old_term)
        signal.signal(signal.SIGINT, old_int)
        lease.release()


def _stop_all(procs: List['_Proc']) -> None:
    """SIGINT to every process group at once, then SIGTERM, then SIGKILL, bounded waits."""
    for sig, wait_s in ((signal.SIGINT, 8.0), (signal.SIGTERM, 3.0), (signal.SIGKILL, 5.0)):
        alive = [p for p in procs if p.popen.poll() is None]
        if not alive:
            break
        for p in alive:
            try:
                os.killpg(p.popen.pid, sig)
            except ProcessLookupError:
                pass
        end = time.monotonic() + wait_s
        while time.monotonic() < end and any(p.popen.poll() is None for p in alive):
            time.sleep(0.05)
    for p in procs:  # any member of a group that outlived it
        try:
            os.killpg(p.popen.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        try:
            p.popen.wait(1.0)
        except subprocess.TimeoutExpired:
            pass


_INTERRUPTED = threading.Event()


def _raise_interrupt(signum, frame):
    _INTERRUPTED.set()
    raise KeyboardInterrupt


def _fail(reason: str, procs: Dict[str, _Proc]) -> int:
    print(f'soft-gripper demo: {reason}', file=sys.stderr)
    for n, p in procs.items():
        state = 'running' if p.popen.poll() is None else f'exited {p.popen.returncode}'
        print(f'--- {n} ({state}), {p.out}:\n{p.tail()}', file=sys.stderr)
    return EXIT_FAILED


class _Observer:
    """The demo's own node: records joint states, both poses and the fingertip wrenches."""

    def __init__(self, domain: int):
        from geometry_msgs.msg import PoseStamped, WrenchStamped
        from sensor_msgs.msg import JointState

        from .nodes.contract import MONITOR_QOS
        from .nodes.node_support import private_node

        self.context, self.node, self.executor = private_node('demo_observer', domain)
        qos = MONITOR_QOS
        self.js, self.sim, self.pred = [], [], []
        self.node.create_subscription(JointState, '/joint_states', self.js.append, qos)
        self.node.create_subscription(PoseStamped, '/object_pose/simulated', self.sim.append, qos)
        self.node.create_subscription(PoseStamped, '/object_pose/predicted', self.pred.append, qos)
        self.wrench_r, self.wrench_l = [], []
        self.node.create_subscription(
            WrenchStamped, '/fingertip/right/wrench', self.wrench_r.append, qos
        )
        self.node.create_subscription(
            WrenchStamped, '/fingertip/left/wrench', self.wrench_l.append, qos
        )

    def unmatched(self) -> List[str]:
        """Topics on which no publisher is matched to this node yet (discovery still going)."""
        return [s.topic_name for s in self.node.subscriptions if s.get_publisher_count() == 0]

    def wait_matched(self, deadline: float) -> List[str]:
        """Spin until every subscription has a matched publisher; the topics still without.

        Readiness lines say a node is up, not that this process has discovered it: on a
        busy host matching can take seconds, and what is published before it is lost.
        """
        while (missing := self.unmatched()) and time.monotonic() < deadline:
            if _INTERRUPTED.is_set():
                raise KeyboardInterrupt
            self.spin(0.05)
        return missing

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=min(left, 0.05))

    def close(self) -> None:
        from .nodes.node_support import close_private_node

        close_private_node(self.context, self.node, self.executor)


def main(argv=None) -> int:
    """``python -m soft_gripper.demo``: the same as ``soft-gripper demo``."""
    import faulthandler

    faulthandler.register(signal.SIGUSR1)  # `kill -USR1 <pid>` prints where it is
    p = argparse.ArgumentParser(
        prog='soft-gripper demo',
        description=__doc__.split('\n\n')[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _arguments(p)
    return run(p.parse_args(argv))


if __name__ == '__main__':
    raise SystemExit(main())
