"""Start the CiA 402 drive emulator (tools/cia402_emulator.py, a test fixture) as a process
and ``cia402_driver`` on its SLCAN pseudo-terminal."""

from __future__ import annotations

import sys
from pathlib import Path

EMULATOR = Path(__file__).resolve().parents[2] / 'tools' / 'cia402_emulator.py'


def start_emulator(ros_processes, *args: str):
    """The emulator process and the pty path the driver must open."""
    emu = ros_processes.start_command([sys.executable, str(EMULATOR), *args], name='emulator')
    m = ros_processes.wait_for_log(emu, r'SLCAN adapter on (/dev/pts/\d+)', timeout=30)
    return emu, m.group(1)


def start_driver(
    ros_processes, pty: str, *, rate_hz: float = 100.0, torque_timeout_s: float = 1.0, **params
):
    """``cia402_driver`` on the emulator's pty, with further ``params``. The torque timeout
    is widened from the default 0.1 s: on a loaded shared machine the Python PID can stall
    that long. The loop runs at 100 Hz, not the default 200: here the emulated drives, the
    driver, the controller, the sequencer and the test share two cores, and at 200 Hz the
    driver alone needs a third of one — a host that falls behind makes the drives' answers
    trail the SYNCs, which the driver rightly stops on (its lag check), failing the test for
    the host's sake (emulated.yaml widens ``bus.max_lag_s`` to 0.5 s for the same reason:
    once at start-up the answers trailed by 18 periods at 100 Hz under CI's load)."""
    from node_helpers import ros_args

    drv = ros_processes.start(
        'cia402_driver',
        *ros_args(
            drive_config='emulated',
            can_channel=pty,
            pacing='free_run',
            state_rate_hz=rate_hz,
            torque_timeout_s=torque_timeout_s,
            # as a hardware host would run it (ros2_control raises its loop's priority too)
            nice=-10,
            **params,
        ),
    )
    ros_processes.wait_for_log(drv, r'cia402_driver: 2 drives on slcan', timeout=30)
    return drv
