"""The drive parameter file as frozen dataclasses: the bus (:class:`BusConfig`) and one
:class:`~.units.JointDrive` per joint (:class:`DriveConfig`). The YAML file is read and
validated by :mod:`soft_gripper.io.drive_files`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

from .units import JointDrive


class DriveConfigError(ValueError):
    """A bad drive parameter file: names the file, the key and the value."""

    def __init__(self, source: str, key: str, value, reason: str) -> None:
        self.source, self.key, self.value, self.reason = source, key, value, reason
        super().__init__(f'{source}: {key} = {value!r}: {reason}')


VELOCITY_UNITS = ('increments_per_s', 'rpm')
SYNC_MODES = ('producer', 'external')


@dataclass(frozen=True)
class BusConfig:
    """The CAN bus and the timing of the drives on it.

    Attributes
    ----------
    interface, channel : str
        python-can interface and channel (``socketcan``/``can0``, ``slcan``/
        ``/dev/ttyACM0``, ``pcan``/``PCAN_USBBUS1``, ``virtual``/any name).
    bitrate : int
        bit/s (ignored by interfaces that have none).
    sync : str
        ``producer``: the driver sends SYNC once per loop period; ``external``:
        another device does, the driver follows it.
    heartbeat_period_ms : int
        Written to each drive's 0x1017.
    heartbeat_timeout_s : float
        A drive whose last heartbeat is older is reported lost (and the other
        drives are stopped).
    sync_timeout_periods : float
        External SYNC: no SYNC for this many loop periods is a fault.
    enable_timeout_s : float
        Bound of the enable sequence per drive.
    max_lag_s : float
        The drives' answers (TPDO1) may trail the SYNCs by at most this much, and for at
        most this long, before the positions count as stale and the drives are stopped.
        0.1 s suits a real bus with its own drive processors; an emulator sharing the
        host's CPU with the driver needs more.
    """

    interface: str = 'socketcan'
    channel: str = 'can0'
    bitrate: int = 1_000_000
    sync: str = 'producer'
    heartbeat_period_ms: int = 50
    heartbeat_timeout_s: float = 0.2
    sync_timeout_periods: float = 20.0
    enable_timeout_s: float = 2.0
    max_lag_s: float = 0.1


@dataclass(frozen=True)
class DriveConfig:
    """The whole parameter file: the bus and one :class:`JointDrive` per joint."""

    bus: BusConfig
    joints: Tuple[JointDrive, ...]
    source: str = '<dict>'

    def joint(self, name: str) -> JointDrive:
        for j in self.joints:
            if j.joint == name:
                return j
        raise KeyError(name)
