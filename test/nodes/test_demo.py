"""soft-gripper demo: a short run end to end, Ctrl-C cleanup, a missing recorder."""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from pathlib import Path

import pytest
from deps import require  # noqa: E402

require('rclpy')

pytestmark = pytest.mark.ros


def _processes_with(text: str):
    """PIDs of live processes whose environment contains ``text``."""
    found = []
    for d in Path('/proc').iterdir():
        if not d.name.isdigit() or int(d.name) == os.getpid():
            continue
        try:
            if text.encode() in (d / 'environ').read_bytes():
                stat = (d / 'stat').read_text().rsplit(')', 1)[1].split()[0]
                if stat != 'Z':
                    found.append(int(d.name))
        except OSError:
            continue
    return found


def test_demo_short_sequence_prints_the_table_and_cleans_up(ros_processes, tmp_path):
    logs, out = tmp_path / 'logs', tmp_path / 'rows.json'
    demo = ros_processes.start_command(
        [
            sys.executable,
            '-m',
            'soft_gripper.demo',
            '--hold-s',
            '0.5',
            '--timeout',
            '200',
            '--log-dir',
            str(logs),
            '--json',
            str(out),
        ],
        name='demo',
    )
    assert ros_processes.wait_for_exit(demo, 240) == 0, demo.describe()
    text = demo.stdout()
    assert 'predicted − simulated' in text and 'desired (deg)' in text
    rows = json.loads(out.read_text())['rows']
    assert [r['motion'] for r in rows] == list(range(1, 9))
    assert all(r['reached_deg'] and r['simulated'] for r in rows), rows
    assert rows[0]['predicted'] and abs(rows[0]['difference'][1]) < 1e-2
    assert _processes_with(str(logs)) == [], 'node processes outlived the demo'


def test_demo_ctrl_c_stops_every_node(ros_processes, tmp_path):
    logs = tmp_path / 'logs'
    demo = ros_processes.start_command(
        [sys.executable, '-m', 'soft_gripper.demo', '--timeout', '120', '--log-dir', str(logs)],
        name='demo',
    )
    ros_processes.wait_for_log(demo, r'playing the sequence', timeout=60)
    assert len(_processes_with(str(logs))) >= 4
    os.kill(demo.pid, signal.SIGINT)
    assert ros_processes.wait_for_exit(demo, 60) == 130, demo.describe()
    deadline = time.monotonic() + 5
    while _processes_with(str(logs)) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _processes_with(str(logs)) == [], 'node processes outlived Ctrl-C'


def test_demo_record_without_recorder_is_a_clear_error(monkeypatch, capsys):
    from soft_gripper import demo

    monkeypatch.setattr(
        demo, 'find_executable', lambda n: None if n == 'bag_recorder' else f'/bin/{n}'
    )
    p = argparse.ArgumentParser()
    demo.add_parser(p.add_subparsers())
    args = p.parse_args(['demo', '--record', '/tmp/nowhere'])
    assert args.func(args) == demo.EXIT_USAGE
    assert 'bag_recorder' in capsys.readouterr().err


def test_demo_normal_forces_from_the_wrench_topics_equal_the_core_multipliers():
    """The demo's tension check reads λᴴ back from the published wrenches and pose: it must
    give the core's multipliers (an independent path: Φᵀλ projected on the face normal)."""
    import dataclasses
    import math as _m

    from soft_gripper.core.hardware import SimulatedGripper
    from soft_gripper.demo import normal_forces
    from soft_gripper.io.scene_files import load_scene
    from soft_gripper.nodes import messages as msgs

    scene = load_scene('table2')
    scene = dataclasses.replace(scene, initial_grasp=(_m.radians(20), _m.radians(-10)))
    sim = SimulatedGripper(scene)

    def read_back(t):
        w = sim.contact_wrenches()
        x, y, th = sim.object_pose()
        pose = msgs.pose_stamped(t, 'gripper_base', x, y, th)
        wr = [msgs.wrench_stamped(t, 'gripper_base', *w[0])]
        wl = [msgs.wrench_stamped(t, 'gripper_base', *w[1])]
        return normal_forces((wr, wl), [pose])[t], sim.evaluation().lam

    got, lam = read_back(0.0)  # the held grasp: both pressed
    assert got == pytest.approx((lam[0], lam[1]), rel=1e-12, abs=1e-12)
    assert min(got) > 1.0
    sim.advance([5.0, -3.0], 1e-3)  # the left finger opens: it pulls
    got, lam = read_back(0.001)
    assert got == pytest.approx((lam[0], lam[1]), rel=1e-12, abs=1e-12)
    assert got[1] < -1.0


def test_demo_table_tells_no_prediction_from_no_grasp():
    from soft_gripper.demo import format_table

    base = {
        'desired_deg': [-15.0, 25.0],
        'reached_deg': [-15.99, 23.6],
        'simulated': None,
        'predicted': None,
        'difference': None,
        'tension': None,
    }
    log = (
        '[WARN] [1.0] [pose_predictor]: no pose published: the equilibrium at '
        '(-15.987, 23.585) deg is a saddle (Hessian eigenvalues [-6.7e+02]), not a grasp'
    )
    said = format_table([dict(base, motion=7)], log)
    assert 'none (no grasp, see below)' in said and 'is a saddle' in said
    silent = format_table([dict(base, motion=1)], '')
    assert 'no prediction received' in silent and 'no grasp' not in silent
    pulled = format_table(
        [
            dict(
                base,
                motion=2,
                tension={'fingertip': 'right', 'duration_s': 0.002, 'min_normal_force_N': -3.0},
            )
        ],
        log,
    )
    assert 'YES: right pulls, -3.0 N for 2 ms' in pulled and 'tension in motion(s) 2' in pulled
