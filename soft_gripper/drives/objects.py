"""The CiA 301 / CiA 402 object dictionary as the driver uses it: object numbers, the
modes of operation (0x6060) and their supported-mode bits (0x6502), and the texts of the
emergency (EMCY) error codes the driver can meet.

No rclpy, no CAN bus: :mod:`.cia402` gathers this module with the state machine and the
unit conversions for ``cia402_driver`` and ``test/drives/``.
"""

from __future__ import annotations

from typing import Dict, Optional

__all__ = [
    'OBJ_DEVICE_TYPE',
    'OBJ_ERROR_REGISTER',
    'OBJ_COB_ID_SYNC',
    'OBJ_COMM_CYCLE_PERIOD',
    'OBJ_HEARTBEAT_PRODUCER',
    'OBJ_RPDO_COMM',
    'OBJ_RPDO_MAP',
    'OBJ_TPDO_COMM',
    'OBJ_TPDO_MAP',
    'OBJ_ERROR_CODE',
    'OBJ_CONTROLWORD',
    'OBJ_STATUSWORD',
    'OBJ_QUICK_STOP_OPTION',
    'OBJ_MODES_OF_OPERATION',
    'OBJ_MODES_DISPLAY',
    'OBJ_POSITION_ACTUAL',
    'OBJ_VELOCITY_ACTUAL',
    'OBJ_TARGET_TORQUE',
    'OBJ_MAX_TORQUE',
    'OBJ_MOTOR_RATED_TORQUE',
    'OBJ_TORQUE_ACTUAL',
    'OBJ_SUPPORTED_MODES',
    'PERMILLE',
    'INT16_MAX',
    'INT32_MAX',
    'MODE_PROFILE_TORQUE',
    'MODE_CST',
    'SUPPORTED_MODE_BITS',
    'MODE_NAMES',
    'mode_supported',
    'choose_torque_mode',
    'EMCY_TEXT',
    'emcy_text',
]

# --------------------------------------------------------------------------- objects
# CiA 301 communication profile
OBJ_DEVICE_TYPE = 0x1000  #: UNSIGNED32; low 16 bits 402 for a drive
OBJ_ERROR_REGISTER = 0x1001  #: UNSIGNED8
OBJ_COB_ID_SYNC = 0x1005  #: UNSIGNED32
OBJ_COMM_CYCLE_PERIOD = 0x1006  #: UNSIGNED32, µs: the SYNC period the drive expects
OBJ_HEARTBEAT_PRODUCER = 0x1017  #: UNSIGNED16, ms
OBJ_RPDO_COMM = 0x1400  #: 0x1400 + n-1: RPDO n communication parameters
OBJ_RPDO_MAP = 0x1600  #: 0x1600 + n-1: RPDO n mapping
OBJ_TPDO_COMM = 0x1800
OBJ_TPDO_MAP = 0x1A00
# CiA 402 drive profile
OBJ_ERROR_CODE = 0x603F  #: UNSIGNED16: the last fault's error code
OBJ_CONTROLWORD = 0x6040  #: UNSIGNED16
OBJ_STATUSWORD = 0x6041  #: UNSIGNED16
OBJ_QUICK_STOP_OPTION = 0x605A  #: INTEGER16
OBJ_MODES_OF_OPERATION = 0x6060  #: INTEGER8
OBJ_MODES_DISPLAY = 0x6061  #: INTEGER8
OBJ_POSITION_ACTUAL = 0x6064  #: INTEGER32, increments
OBJ_VELOCITY_ACTUAL = 0x606C  #: INTEGER32, velocity units
OBJ_TARGET_TORQUE = 0x6071  #: INTEGER16, ‰ of rated torque
OBJ_MAX_TORQUE = 0x6072  #: UNSIGNED16, ‰ of rated torque
OBJ_MOTOR_RATED_TORQUE = 0x6076  #: UNSIGNED32, mN·m
OBJ_TORQUE_ACTUAL = 0x6077  #: INTEGER16, ‰ of rated torque
OBJ_SUPPORTED_MODES = 0x6502  #: UNSIGNED32, one bit per mode

PERMILLE = 1000.0  #: target/actual torque unit: rated torque / 1000
INT16_MAX = 32767
INT32_MAX = 2**31 - 1

# --------------------------------------------------------------------------- modes
MODE_PROFILE_TORQUE = 4  #: 0x6060 value of profile torque mode (tq)
MODE_CST = 10  #: 0x6060 value of cyclic synchronous torque mode
#: 0x6502 bit of each mode value
SUPPORTED_MODE_BITS = {
    1: 0,
    2: 1,
    3: 2,
    MODE_PROFILE_TORQUE: 3,
    6: 5,
    7: 6,
    8: 7,
    9: 8,
    MODE_CST: 9,
}
MODE_NAMES = {MODE_PROFILE_TORQUE: 'profile torque', MODE_CST: 'cyclic synchronous torque'}


def mode_supported(supported_bits: int, mode: int) -> bool:
    """Whether the 0x6502 value ``supported_bits`` lists ``mode`` (a 0x6060 value)."""
    return bool(supported_bits >> SUPPORTED_MODE_BITS[mode] & 1)


def choose_torque_mode(supported_bits: int) -> Optional[int]:
    """CST where the drive has it, else profile torque, else ``None``."""
    for mode in (MODE_CST, MODE_PROFILE_TORQUE):
        if mode_supported(supported_bits, mode):
            return mode
    return None


# --------------------------------------------------------------------------- EMCY codes
#: Emergency error codes (CiA 301 table of error codes, CiA 402 additions); the
#: most specific entry wins, then the class (high byte, then high nibble).
EMCY_TEXT: Dict[int, str] = {
    0x0000: 'error reset or no error',
    0x1000: 'generic error',
    0x2000: 'current',
    0x2300: 'current, device output side',
    0x2310: 'continuous over-current',
    0x2320: 'short circuit / earth leakage',
    0x3000: 'voltage',
    0x3210: 'DC link over-voltage',
    0x3220: 'DC link under-voltage',
    0x4000: 'temperature',
    0x4210: 'excess temperature device',
    0x4310: 'excess temperature drive',
    0x5000: 'device hardware',
    0x6000: 'device software',
    0x7000: 'additional modules',
    0x7121: 'motor blocked',
    0x7300: 'sensor',
    0x7305: 'incremental sensor 1 fault',
    0x8000: 'monitoring',
    0x8100: 'communication',
    0x8110: 'CAN overrun (objects lost)',
    0x8120: 'CAN in error passive mode',
    0x8130: 'life guard error or heartbeat error',
    0x8140: 'recovered from bus off',
    0x8200: 'protocol error',
    0x8210: 'PDO not processed due to length error',
    0x8250: 'RPDO timeout',
    0x8611: 'following error',
    0x9000: 'external error',
    0xF000: 'additional functions',
    0xFF00: 'device specific',
}


def emcy_text(code: int) -> str:
    """The text of EMCY / 0x603F error code ``code`` (``'unknown'`` if unlisted)."""
    for key in (code, code & 0xFF00, code & 0xF000):
        if key in EMCY_TEXT:
            return EMCY_TEXT[key]
    return 'unknown'
