"""The host process's share of the CPU: a drive loop that is starved falls behind the bus.

A CiA 402 drive answers every SYNC on its own processor; the process that sends the SYNCs
and reads the answers shares the host's cores with everything else. Starved on a loaded
host, it reads the answers late, and the driver stops the drives on lag (stale positions).
A higher scheduling priority (``nice`` below 0) keeps it in step where the host permits it;
ros2_control raises its control thread's priority for the same reason.
"""

from __future__ import annotations

import os

__all__ = ['change_priority']


def change_priority(delta: int) -> str:
    """Add ``delta`` to this process's nice value (negative = higher priority).

    Parameters
    ----------
    delta : int
        Change of the nice value; 0 leaves it.

    Returns
    -------
    str
        What happened, for the log: the new nice value, or why it is unchanged (raising
        the priority needs CAP_SYS_NICE or a matching ``RLIMIT_NICE``).
    """
    now = os.getpriority(os.PRIO_PROCESS, 0)
    if not delta:
        return f'priority unchanged (nice {now})'
    try:
        os.setpriority(os.PRIO_PROCESS, 0, now + int(delta))
    except OSError as exc:
        return f'priority unchanged (nice {now}): {exc.strerror}'
    return f'priority changed (nice {now} -> {os.getpriority(os.PRIO_PROCESS, 0)})'
