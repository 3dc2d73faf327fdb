"""CiA 402 (CANopen drive profile) logic that needs neither rclpy nor a CAN bus: one
import for ``cia402_driver``, the CANopen master, the emulator and ``test/drives/``.

The layers are thin files of their own (as ros2_canopen keeps them apart); this module
gathers their names:

* :mod:`.objects` -- the object numbers the driver uses (CiA 301 communication objects,
  CiA 402 drive objects), the modes of operation (0x6060) and supported-mode bits
  (0x6502), and the texts of the emergency (EMCY) error codes;
* :mod:`.state_machine` -- the power state machine: statusword -> :class:`State`, the
  controlword commands, :func:`enable_step`;
* :mod:`.units` -- the unit conversions of one joint (:class:`JointDrive`);
* :mod:`.config` -- the parameter file as frozen, validated dataclasses with units;
* :mod:`soft_gripper.io.drive_files` -- reading that file (:func:`load_drive_config`),
  every error naming file, key and value.
"""

from __future__ import annotations

from ..io.drive_files import drive_config_from_dict, load_drive_config, resolve_drive_config
from .config import SYNC_MODES, VELOCITY_UNITS, BusConfig, DriveConfig, DriveConfigError
from .objects import *  # noqa: F401,F403  (the object dictionary, modes, EMCY texts)
from .objects import __all__ as _objects
from .state_machine import *  # noqa: F401,F403  (states, statusword, controlword)
from .state_machine import __all__ as _states
from .units import JointDrive

__all__ = [
    *_objects,
    *_states,
    'JointDrive',
    'BusConfig',
    'DriveConfig',
    'DriveConfigError',
    'VELOCITY_UNITS',
    'SYNC_MODES',
    'drive_config_from_dict',
    'load_drive_config',
    'resolve_drive_config',
]
