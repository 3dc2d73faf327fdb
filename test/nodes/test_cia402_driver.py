"""cia402_driver over an emulated CAN bus, across processes: the emulator is an SLCAN
USB-CAN adapter on a pseudo-terminal (this kernel has no vcan), the driver opens it with
python-can's slcan interface as it would a real adapter."""

from __future__ import annotations

import os
import re
import signal
from dataclasses import dataclass

import numpy as np
import pytest
from cia402_helpers import start_driver, start_emulator
from node_helpers import SUMMARY_RE, deep_qos, matched_publisher

pytestmark = pytest.mark.ros

WALL = ('--ros-args', '-p', 'use_sim_time:=false')
#: No load on the emulated motors: like on dc_motor_driver the PID's integral removes the
#: offset, so each motion ends at its set-point to well within this (the ‰ torque step,
#: 0.0168 N·m at the joint, against K_P = 300 N·m/rad, leaves < 0.01°).
REACHED_DEG = 0.1


def _torque(*v):
    from std_msgs.msg import Float64MultiArray

    return Float64MultiArray(data=[float(x) for x in v])


def _diag(diags, node='cia402_driver'):
    return [s for d in diags for s in d.status if s.hardware_id == node]


def test_table2_through_pid_and_cia402_driver(ros_processes, ros_node):
    """Table II by grasp_sequencer → pid_controller → cia402_driver → emulated drives."""
    from sensor_msgs.msg import JointState

    emu, pty = start_emulator(ros_processes)
    start_driver(ros_processes, pty)
    js = ros_node.subscribe('/joint_states', JointState, deep_qos())
    # the controller first, connected to the driver, then the sequencer (which starts as
    # soon as the controller subscribes to its reference)
    ros_processes.start('pid_controller', *WALL)
    ros_node.wait_for(
        lambda: ros_node.node.count_subscribers('/joint_states') >= 2,
        what='the controller to subscribe to /joint_states',
    )
    ros_node.spin_for(1.0)
    seq = ros_processes.start('grasp_sequencer', *WALL)
    ros_node.wait_for(
        lambda: not seq.running(),
        timeout=120,
        what='the sequencer to play Table II on the wall clock',
    )
    assert ros_processes.wait_for_exit(seq, 5) == 0, seq.describe()
    summary = SUMMARY_RE.findall(seq.stdout())
    assert len(summary) == 8, seq.stdout()
    for k, d1, d2, r1, r2, e1, e2, settle in summary:
        assert abs(float(e1)) < REACHED_DEG and abs(float(e2)) < REACHED_DEG, (k, d1, d2, r1, r2)
        assert float(settle) < 1.0, (k, settle)
    # the joint states are the emulated drives' encoders, converted (both joints moved)
    q = np.degrees([s.position for s in js])
    assert q[:, 0].max() > 19.0 and q[:, 1].max() > 24.0 and q[:, 0].min() < -14.0
    assert 'Fault' not in emu.output()


@dataclass
class _Rig:
    """The emulated drives, the driver on them, its /diagnostics and the torque stream."""

    ros_processes: object
    ros_node: object
    emu: object
    drv: object
    diags: list
    timer: object

    def assert_stopped(self, cause_re, alive=(1, 2), prefix=r'drives stopped: ', mark=None):
        """The driver stopped the drives for ``cause_re``, said so, and they stay stopped.

        (mark: only what the processes logged since; a second stop in one test must not
        be found in the lines of the first)"""
        ros_node, emu, drv, diags = self.ros_node, self.emu, self.drv, self.diags
        mark = mark or {}
        n_diags = len(diags) if mark else 0
        _wait_for_new_log(ros_node, drv, prefix + cause_re, mark)
        # every drive still on the bus: zero torque and disabled (a faulted one stays in Fault)
        for node in alive:
            _wait_for_new_log(
                ros_node,
                emu,
                rf'node {node}: Operation enabled -> '
                rf'(Quick stop active|Fault reaction active)',
                mark,
            )
        ros_node.wait_for(
            lambda: any(
                s.level == b'\x02' and re.search(cause_re, s.message)
                for s in _diag(diags[n_diags:])
            ),
            what='/diagnostics at ERROR naming the cause',
        )
        # latched: torque commands keep coming, the drives stay disabled
        n = len(re.findall(r'-> Operation enabled', emu.output()))
        ros_node.spin_for(0.5)
        assert len(re.findall(r'-> Operation enabled', emu.output())) == n
        assert drv.running()


def _enabled_rig(ros_processes, ros_node, *emu_args, torque_timeout_s=1.0) -> _Rig:
    from diagnostic_msgs.msg import DiagnosticArray

    emu, pty = start_emulator(ros_processes, *emu_args)
    drv = start_driver(
        ros_processes, pty, torque_timeout_s=torque_timeout_s, diagnostics_period_s=0.2
    )
    diags = ros_node.subscribe('/diagnostics', DiagnosticArray)
    pub = matched_publisher(ros_node, '/effort_controller/commands')
    timer = ros_node.node.create_timer(0.02, lambda: pub.publish(_torque(0.3, 0.3)))
    return _Rig(ros_processes, ros_node, emu, drv, diags, timer)


def _mark(*procs):
    """Where each process's output ends now: a later wait looks only at what follows."""
    return {id(p): (len(p.stdout()), len(p.stderr())) for p in procs}


def _wait_for_new_log(ros_node, proc, regex, mark, timeout=20.0):
    """Bounded wait for ``regex`` in what ``proc`` logged after ``mark`` (``_mark``)."""
    n_out, n_err = mark.get(id(proc), (0, 0))
    ros_node.wait_for(
        lambda: (
            re.search(regex, proc.stdout()[n_out:], re.MULTILINE)
            or re.search(regex, proc.stderr()[n_err:], re.MULTILINE)
        ),
        timeout=timeout,
        what=f'{proc.name} to log /{regex}/',
    )


@pytest.mark.parametrize(
    'event, cause',
    [
        (
            'fault@0.5:2:0x2310',
            r'left_finger_joint \(node 2\): emcy: .*error code 0x2310 '
            r'\(continuous over-current\)',
        ),
        ('heartbeat@0.5:1', r'right_finger_joint \(node 1\): heartbeat: no heartbeat for 0\.\d+ s'),
    ],
)
def test_drive_fault_and_lost_heartbeat_stop_the_drives(ros_processes, ros_node, event, cause):
    from std_srvs.srv import Trigger

    rig = _enabled_rig(ros_processes, ros_node, '--inject', event)
    emu, drv, diags = rig.emu, rig.drv, rig.diags
    rig.assert_stopped(cause, alive=(1, 2) if event.startswith('fault') else (2,))
    res = ros_node.call_service(Trigger, '/cia402_driver/reset')
    if event.startswith('fault'):
        assert res.success, res.message
        ros_processes.wait_for_log(emu, r'node 2: Fault -> Switch on disabled \(fault reset')
        ros_node.wait_for(
            lambda: _diag(diags) and _diag(diags)[-1].level == b'\x00',
            what='/diagnostics back to OK after ~/reset',
        )
    else:
        assert not res.success and 'no heartbeat' in res.message, res.message
    # a library's own messages (canopen's 'Transfer aborted by client with code ...' after
    # an SDO timeout) do not reach the user raw
    assert 'Transfer aborted' not in drv.output(), drv.output()


def test_late_sync_and_stale_torques_stop_the_drives(ros_processes, ros_node):
    from std_srvs.srv import Trigger

    # (timeouts sized for a loaded machine: a stall of the test's publisher or of the driver
    # shorter than these must not stop the drives before the test provokes it)
    rig = _enabled_rig(ros_processes, ros_node, '--sync-timeout-s', '0.5', torque_timeout_s=1.0)
    emu, drv = rig.emu, rig.drv
    ros_node.spin_for(1.0)
    # the driver stalls (as a loaded host would): the drives see SYNC late and fault
    os.kill(drv.pid, signal.SIGSTOP)
    try:
        ros_processes.wait_for_log(emu, r'node 1: SYNC late by \d+\.\d+ s', timeout=10)
    finally:
        os.kill(drv.pid, signal.SIGCONT)
    # (after the stall the driver may first find its own torque stream stale; the drives'
    # EMCY is then reported as well, in the log and on /diagnostics)
    rig.assert_stopped(
        r'\w+_finger_joint \(node \d\): emcy: .*error code 0x8100 \(communication\)',
        prefix=r'(drives stopped|also): ',
    )
    res = ros_node.call_service(Trigger, '/cia402_driver/reset')
    assert res.success, res.message
    ros_node.spin_for(0.5)
    # the torque stream stops: the driver stops the drives (found in the lines logged from
    # here on: the first stop may have been a torque timeout too)
    mark = _mark(emu, drv)
    rig.timer.cancel()
    rig.assert_stopped(
        r'controller \(node 0\): torque_timeout: no valid torque command for '
        r'(\d+\.\d+) s \(torque_timeout_s = 1\.0 s\)',
        mark=mark,
    )
    stale = re.findall(
        r'drives stopped: controller \(node 0\): torque_timeout: no valid '
        r'torque command for (\d+\.\d+) s',
        drv.stderr()[mark[id(drv)][1] :],
    )
    assert stale and float(stale[0]) >= 1.0, stale


def test_ctrl_c_disables_the_drives_before_exit(ros_processes, ros_node):
    rig = _enabled_rig(ros_processes, ros_node)
    emu, drv = rig.emu, rig.drv
    ros_node.spin_for(0.5)
    ros_processes.kill(drv, signal.SIGINT)
    assert ros_processes.wait_for_exit(drv, 20) == 0, drv.describe()
    out = drv.output()
    for line in (
        'right_finger_joint (node 1): disabled, Switch on disabled',
        'left_finger_joint (node 2): disabled, Switch on disabled',
    ):
        assert line in out, out
    # the driver read the disabled statusword back from each drive before exiting
    for node in (1, 2):
        assert re.search(rf'node {node}: Operation enabled -> Quick stop active', emu.output())
        assert re.search(rf'node {node}: .* -> Switch on disabled', emu.output())
