"""CiA 402 (CANopen drive profile) logic that needs neither rclpy nor a CAN bus.

What is here, each written once and used by ``cia402_driver`` (and checked
by ``test/drives/``):

* the object numbers the driver uses (CiA 301 communication objects, CiA 402
  drive objects), as named constants;
* the power state machine: :func:`decode_statusword` (statusword 0x6041 →
  :class:`State`), the controlword 0x6040 commands, and :func:`enable_step`
  (the next command on the way to *Operation enabled*);
* the modes of operation (0x6060) and the supported-modes bits (0x6502);
* the unit conversions of one joint (:class:`JointDrive`):

  - position: ``θ = s · counts · 2π / (N · cpr)``  (counts are motor-side
    encoder increments, 0x6064; ``N`` the gear ratio, ``s`` = ±1 the
    direction sign);
  - velocity: ``ω = s · v · 2π / (N · cpr)`` for a drive reporting
    increments per second (0x606C), or ``ω = s · v · 2π / (60 · N)`` for one
    reporting motor revolutions per minute;
  - torque: the joint torque ``τ`` is ``N`` times the motor torque, and
    CiA 402's target torque (0x6071) is in thousandths of the motor's rated
    torque ``τ_r`` (0x6076), so ``t‰ = round(1000 · s · τ / (N · τ_r))`` and
    back ``τ = s · t‰ · N · τ_r / 1000``;

* the drive parameter file (YAML) as frozen, validated dataclasses with
  units (:func:`load_drive_config`), every error naming file, key and value;
* the text of the emergency (EMCY) error codes the driver can meet.

Notation: CiA 402 numbers states and transitions as in its state diagram
(transitions 0-16); the docstrings below cite them.
"""

from __future__ import annotations

import enum
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Optional, Sequence, Tuple, Union

import yaml

# --------------------------------------------------------------------------- objects
# CiA 301 communication profile
OBJ_DEVICE_TYPE = 0x1000           #: UNSIGNED32; low 16 bits 402 for a drive
OBJ_ERROR_REGISTER = 0x1001        #: UNSIGNED8
OBJ_COB_ID_SYNC = 0x1005           #: UNSIGNED32
OBJ_COMM_CYCLE_PERIOD = 0x1006     #: UNSIGNED32, µs: the SYNC period the drive expects
OBJ_HEARTBEAT_PRODUCER = 0x1017    #: UNSIGNED16, ms
OBJ_RPDO_COMM = 0x1400             #: 0x1400 + n-1: RPDO n communication parameters
OBJ_RPDO_MAP = 0x1600              #: 0x1600 + n-1: RPDO n mapping
OBJ_TPDO_COMM = 0x1800
OBJ_TPDO_MAP = 0x1A00
# CiA 402 drive profile
OBJ_ERROR_CODE = 0x603F            #: UNSIGNED16: the last fault's error code
OBJ_CONTROLWORD = 0x6040           #: UNSIGNED16
OBJ_STATUSWORD = 0x6041            #: UNSIGNED16
OBJ_QUICK_STOP_OPTION = 0x605A     #: INTEGER16
OBJ_MODES_OF_OPERATION = 0x6060    #: INTEGER8
OBJ_MODES_DISPLAY = 0x6061         #: INTEGER8
OBJ_POSITION_ACTUAL = 0x6064       #: INTEGER32, increments
OBJ_VELOCITY_ACTUAL = 0x606C       #: INTEGER32, velocity units
OBJ_TARGET_TORQUE = 0x6071         #: INTEGER16, ‰ of rated torque
OBJ_MAX_TORQUE = 0x6072            #: UNSIGNED16, ‰ of rated torque
OBJ_MOTOR_RATED_TORQUE = 0x6076    #: UNSIGNED32, mN·m
OBJ_TORQUE_ACTUAL = 0x6077         #: INTEGER16, ‰ of rated torque
OBJ_SUPPORTED_MODES = 0x6502       #: UNSIGNED32, one bit per mode

PERMILLE = 1000.0                  #: target/actual torque unit: rated torque / 1000
INT16_MAX = 32767
INT32_MAX = 2 ** 31 - 1

# --------------------------------------------------------------------------- modes
MODE_PROFILE_TORQUE = 4            #: 0x6060 value of profile torque mode (tq)
MODE_CST = 10                      #: 0x6060 value of cyclic synchronous torque mode
#: 0x6502 bit of each mode value
SUPPORTED_MODE_BITS = {1: 0, 2: 1, 3: 2, MODE_PROFILE_TORQUE: 3, 6: 5, 7: 6, 8: 7, 9: 8,
                       MODE_CST: 9}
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


# --------------------------------------------------------------------------- states
class State(enum.Enum):
    """The CiA 402 power states."""

    NOT_READY_TO_SWITCH_ON = 'Not ready to switch on'
    SWITCH_ON_DISABLED = 'Switch on disabled'
    READY_TO_SWITCH_ON = 'Ready to switch on'
    SWITCHED_ON = 'Switched on'
    OPERATION_ENABLED = 'Operation enabled'
    QUICK_STOP_ACTIVE = 'Quick stop active'
    FAULT_REACTION_ACTIVE = 'Fault reaction active'
    FAULT = 'Fault'


#: (mask, value) of the statusword bits 0-3, 5, 6 per state (CiA 402 statusword table)
_STATE_PATTERNS = (
    (0x4F, 0x00, State.NOT_READY_TO_SWITCH_ON),
    (0x4F, 0x40, State.SWITCH_ON_DISABLED),
    (0x6F, 0x21, State.READY_TO_SWITCH_ON),
    (0x6F, 0x23, State.SWITCHED_ON),
    (0x6F, 0x27, State.OPERATION_ENABLED),
    (0x6F, 0x07, State.QUICK_STOP_ACTIVE),
    (0x4F, 0x0F, State.FAULT_REACTION_ACTIVE),
    (0x4F, 0x08, State.FAULT),
)
#: the statusword each state shows (bits 0-3, 5, 6; "voltage enabled", bit 4, set
#: wherever the power stage is on), for a drive emulator
STATE_STATUSWORDS = {s: v for _, v, s in _STATE_PATTERNS}

SW_VOLTAGE_ENABLED = 1 << 4
SW_WARNING = 1 << 7
SW_REMOTE = 1 << 9
SW_TARGET_REACHED = 1 << 10
SW_INTERNAL_LIMIT = 1 << 11


def decode_statusword(sw: int) -> State:
    """The power state shown by statusword ``sw`` (0x6041).

    Raises
    ------
    ValueError
        If the bits match no state (a drive that is not CiA 402, or a bad mapping).
    """
    for mask, value, state in _STATE_PATTERNS:
        if sw & mask == value:
            return state
    raise ValueError(f'statusword 0x{sw:04X} matches no CiA 402 state (bits 0-3, 5, 6 = '
                     f'0x{sw & 0x6F:02X})')


# controlword 0x6040 commands (bits 0-3 and 7; CiA 402 "device control commands")
CW_SHUTDOWN = 0x0006               #: transitions 2, 6, 8
CW_SWITCH_ON = 0x0007              #: transition 3 (and 5: disable operation)
CW_ENABLE_OPERATION = 0x000F       #: transitions 4, 16
CW_DISABLE_VOLTAGE = 0x0000        #: transitions 7, 9, 10, 12
CW_QUICK_STOP = 0x0002             #: transitions 7, 10, 11
CW_FAULT_RESET = 0x0080            #: transition 15, on the rising edge of bit 7


def enable_step(state: State, allow_fault_reset: bool) -> Optional[int]:
    """The controlword that moves ``state`` one step towards *Operation enabled*.

    fault reset (15) → shutdown (2) → switch on (3) → enable operation (4);
    ``None`` when already enabled, or in *Fault* without ``allow_fault_reset``,
    or in a state the drive leaves by itself (0, 1, 13, 14: wait).
    """
    if state is State.FAULT:
        return CW_FAULT_RESET if allow_fault_reset else None
    return {State.SWITCH_ON_DISABLED: CW_SHUTDOWN,
            State.READY_TO_SWITCH_ON: CW_SWITCH_ON,
            State.SWITCHED_ON: CW_ENABLE_OPERATION,
            State.QUICK_STOP_ACTIVE: CW_DISABLE_VOLTAGE}.get(state)


# --------------------------------------------------------------------------- EMCY codes
#: Emergency error codes (CiA 301 table of error codes, CiA 402 additions); the
#: most specific entry wins, then the class (high byte, then high nibble).
EMCY_TEXT: Dict[int, str] = {
    0x0000: 'error reset or no error',
    0x1000: 'generic error',
    0x2000: 'current', 0x2300: 'current, device output side',
    0x2310: 'continuous over-current', 0x2320: 'short circuit / earth leakage',
    0x3000: 'voltage', 0x3210: 'DC link over-voltage', 0x3220: 'DC link under-voltage',
    0x4000: 'temperature', 0x4210: 'excess temperature device',
    0x4310: 'excess temperature drive',
    0x5000: 'device hardware',
    0x6000: 'device software',
    0x7000: 'additional modules', 0x7121: 'motor blocked', 0x7300: 'sensor',
    0x7305: 'incremental sensor 1 fault',
    0x8000: 'monitoring', 0x8100: 'communication', 0x8110: 'CAN overrun (objects lost)',
    0x8120: 'CAN in error passive mode', 0x8130: 'life guard error or heartbeat error',
    0x8140: 'recovered from bus off', 0x8200: 'protocol error',
    0x8210: 'PDO not processed due to length error', 0x8250: 'RPDO timeout',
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


# --------------------------------------------------------------------------- parameter file
class DriveConfigError(ValueError):
    """A bad drive parameter file: names the file, the key and the value."""

    def __init__(self, source: str, key: str, value, reason: str) -> None:
        self.source, self.key, self.value, self.reason = source, key, value, reason
        super().__init__(f'{source}: {key} = {value!r}: {reason}')


VELOCITY_UNITS = ('increments_per_s', 'rpm')
SYNC_MODES = ('producer', 'external')


@dataclass(frozen=True)
class JointDrive:
    """One joint's drive: CANopen node and the units between joint and drive.

    Attributes
    ----------
    joint : str
        Joint name of the topic contract.
    node_id : int
        CANopen node id, 1-127.
    gear_ratio : float
        N = motor turns per joint turn (> 0).
    counts_per_rev : int
        Encoder increments per motor revolution as the drive counts them
        (4 × lines for a quadrature encoder).
    torque_constant_nm_per_a : float
        k_t of the motor, N·m/A (rated current = rated torque / k_t).
    rated_torque_nm : float
        Motor rated torque τ_r, N·m: the drive's 0x6076 (mN·m) must agree.
    direction : int
        +1 if positive motor counts turn the joint positively, −1 if not.
    max_joint_torque_nm : float
        |τ| limit at the joint, N·m; written to the drive's 0x6072 too.
    min_position_rad, max_position_rad : float
        Joint travel allowed, rad: outside it the driver quick-stops the drive
        (set them inside the mechanical end stops, with the stopping distance).
    velocity_unit : str
        What 0x606C reports: ``increments_per_s`` or ``rpm`` (motor side).
    """

    joint: str
    node_id: int
    gear_ratio: float
    counts_per_rev: int
    torque_constant_nm_per_a: float
    rated_torque_nm: float
    direction: int = 1
    max_joint_torque_nm: float = math.inf
    min_position_rad: float = -math.pi
    max_position_rad: float = math.pi
    velocity_unit: str = 'increments_per_s'

    # -- derived scales -----------------------------------------------------
    @property
    def rad_per_count(self) -> float:
        """Joint radians per motor increment: 2π / (N · cpr)."""
        return 2.0 * math.pi / (self.gear_ratio * self.counts_per_rev)

    @property
    def rated_current_a(self) -> float:
        return self.rated_torque_nm / self.torque_constant_nm_per_a

    @property
    def nm_per_permille(self) -> float:
        """Joint N·m per unit of 0x6071/0x6077: N · τ_r / 1000."""
        return self.gear_ratio * self.rated_torque_nm / PERMILLE

    @property
    def max_torque_permille(self) -> int:
        """0x6072 for ``max_joint_torque_nm`` (capped at the object's range)."""
        if not math.isfinite(self.max_joint_torque_nm):
            return INT16_MAX
        return int(min(INT16_MAX, math.floor(self.max_joint_torque_nm / self.nm_per_permille)))

    # -- conversions --------------------------------------------------------
    def counts_to_rad(self, counts: int) -> float:
        return self.direction * counts * self.rad_per_count

    def rad_to_counts(self, rad: float) -> int:
        return int(round(self.direction * rad / self.rad_per_count))

    def velocity_to_rad_s(self, v: int) -> float:
        if self.velocity_unit == 'rpm':
            return self.direction * v * 2.0 * math.pi / (60.0 * self.gear_ratio)
        return self.direction * v * self.rad_per_count

    def torque_to_permille(self, torque_nm: float) -> int:
        """0x6071 for a joint torque, rounded, saturated at ±``max_torque_permille``."""
        t = int(round(self.direction * torque_nm / self.nm_per_permille))
        lim = self.max_torque_permille
        return max(-lim, min(lim, t))

    def permille_to_torque(self, permille: int) -> float:
        return self.direction * permille * self.nm_per_permille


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
    """

    interface: str = 'socketcan'
    channel: str = 'can0'
    bitrate: int = 1_000_000
    sync: str = 'producer'
    heartbeat_period_ms: int = 50
    heartbeat_timeout_s: float = 0.2
    sync_timeout_periods: float = 20.0
    enable_timeout_s: float = 2.0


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


_JOINT_KEYS = {
    'node_id': (int, 1, 127),
    'gear_ratio': (float, 1e-6, 1e6),
    'counts_per_rev': (int, 1, 2 ** 31 - 1),
    'torque_constant_nm_per_a': (float, 1e-9, 1e3),
    'rated_torque_nm': (float, 1e-9, 1e4),
    'direction': (int, -1, 1),
    'max_joint_torque_nm': (float, 1e-9, math.inf),
    'min_position_deg': (float, -36000.0, 36000.0),
    'max_position_deg': (float, -36000.0, 36000.0),
    'velocity_unit': (str, None, None),
}
_BUS_KEYS = {
    'interface': (str, None, None), 'channel': (str, None, None),
    'bitrate': (int, 10_000, 8_000_000), 'sync': (str, None, None),
    'heartbeat_period_ms': (int, 1, 65535), 'heartbeat_timeout_s': (float, 1e-3, 60.0),
    'sync_timeout_periods': (float, 1.5, 1e6), 'enable_timeout_s': (float, 1e-3, 60.0),
}
_REQUIRED_JOINT = ('node_id', 'gear_ratio', 'counts_per_rev', 'torque_constant_nm_per_a',
                   'rated_torque_nm')


def _value(source: str, key: str, raw, kind, lo, hi):
    if kind is str:
        if not isinstance(raw, str) or not raw:
            raise DriveConfigError(source, key, raw, 'must be a non-empty string')
        return raw
    if isinstance(raw, bool) or not isinstance(raw, (int, float)):
        raise DriveConfigError(source, key, raw, f'must be a number ({kind.__name__})')
    if kind is int and (isinstance(raw, float) and not raw.is_integer()):
        raise DriveConfigError(source, key, raw, 'must be an integer')
    v = kind(raw)
    if not math.isfinite(v) and not (hi == math.inf and v == math.inf):
        raise DriveConfigError(source, key, raw, 'must be finite')
    if not lo <= v <= hi:
        raise DriveConfigError(source, key, raw, f'must be within [{lo:g}, {hi:g}]')
    return v


def _section(source: str, prefix: str, raw: dict, keys: dict) -> dict:
    """Validate the values of one mapping of the file against ``keys``."""
    out = {}
    for k, v in raw.items():
        if k not in keys:
            raise DriveConfigError(source, f'{prefix}.{k}', v,
                                   f'unknown key (known: {", ".join(keys)})')
        out[k] = _value(source, f'{prefix}.{k}', v, *keys[k])
    return out


def drive_config_from_dict(data, source: str = '<dict>',
                           joint_names: Optional[Sequence[str]] = None) -> DriveConfig:
    """Validate a parsed parameter file; see ``config/drives/*.yaml`` for the layout.

    Parameters
    ----------
    data : dict
        ``{'bus': {...}, 'joints': {<joint name>: {...}, ...}}``.
    source : str
        File name for the error messages.
    joint_names : sequence of str, optional
        The joints the node drives, in contract order; each must be in the file.
    """
    if not isinstance(data, dict):
        raise DriveConfigError(source, '<top>', type(data).__name__, 'must be a mapping')
    unknown = set(data) - {'bus', 'joints'}
    if unknown:
        raise DriveConfigError(source, sorted(unknown)[0], data[sorted(unknown)[0]],
                               'unknown key (expected bus, joints)')
    bus_raw = data.get('bus') or {}
    if not isinstance(bus_raw, dict):
        raise DriveConfigError(source, 'bus', bus_raw, 'must be a mapping')
    bus_kw = _section(source, 'bus', bus_raw, _BUS_KEYS)
    if bus_kw.get('sync', 'producer') not in SYNC_MODES:
        raise DriveConfigError(source, 'bus.sync', bus_kw['sync'], f'must be one of {SYNC_MODES}')
    bus = BusConfig(**bus_kw)
    if bus.heartbeat_timeout_s * 1000.0 <= bus.heartbeat_period_ms:
        raise DriveConfigError(source, 'bus.heartbeat_timeout_s', bus.heartbeat_timeout_s,
                               f'must exceed the heartbeat period '
                               f'({bus.heartbeat_period_ms} ms)')

    joints_raw = data.get('joints')
    if not isinstance(joints_raw, dict) or not joints_raw:
        raise DriveConfigError(source, 'joints', joints_raw,
                               'must map each joint name to its drive')
    names = list(joint_names) if joint_names is not None else list(joints_raw)
    joints = []
    for name in names:
        if name not in joints_raw:
            raise DriveConfigError(source, f'joints.{name}', None,
                                   f'missing (the file has {", ".join(map(str, joints_raw))})')
        j = joints_raw[name]
        if not isinstance(j, dict):
            raise DriveConfigError(source, f'joints.{name}', j, 'must be a mapping')
        kw = _section(source, f'joints.{name}', j, _JOINT_KEYS)
        for k in _REQUIRED_JOINT:
            if k not in kw:
                raise DriveConfigError(source, f'joints.{name}.{k}', None, 'missing')
        if kw.get('direction', 1) not in (-1, 1):
            raise DriveConfigError(source, f'joints.{name}.direction', kw['direction'],
                                   'must be +1 or -1')
        if kw.get('velocity_unit', VELOCITY_UNITS[0]) not in VELOCITY_UNITS:
            raise DriveConfigError(source, f'joints.{name}.velocity_unit',
                                   kw['velocity_unit'], f'must be one of {VELOCITY_UNITS}')
        lo = math.radians(kw.pop('min_position_deg', -180.0))
        hi = math.radians(kw.pop('max_position_deg', 180.0))
        if not lo < hi:
            raise DriveConfigError(source, f'joints.{name}.max_position_deg',
                                   math.degrees(hi), 'must exceed min_position_deg')
        joints.append(JointDrive(joint=name, min_position_rad=lo, max_position_rad=hi, **kw))
    ids = [j.node_id for j in joints]
    if len(set(ids)) != len(ids):
        raise DriveConfigError(source, 'joints.*.node_id', ids, 'node ids must be distinct')
    return DriveConfig(bus=bus, joints=tuple(joints), source=source)


def resolve_drive_config(name_or_path: Union[str, os.PathLike]) -> Path:
    """A parameter file by path, or by bare name in the package's ``config/drives/``."""
    p = Path(name_or_path)
    if p.suffix in ('.yaml', '.yml') or p.exists():
        if not p.is_file():
            raise FileNotFoundError(f'drive parameter file {str(p)!r} does not exist')
        return p
    from ..io.scene_files import config_dir
    cand = config_dir() / 'drives' / f'{p}.yaml'
    if not cand.is_file():
        known = sorted(x.stem for x in (config_dir() / 'drives').glob('*.yaml'))
        raise FileNotFoundError(f'drive parameter file {str(name_or_path)!r} is neither a file '
                                f'nor one of config/drives/ (known: {", ".join(known)})')
    return cand


def load_drive_config(name_or_path, joint_names: Optional[Sequence[str]] = None) -> DriveConfig:
    """Read and validate a drive parameter file (see :func:`drive_config_from_dict`)."""
    path = resolve_drive_config(name_or_path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise DriveConfigError(str(path), '<file>', None, f'is not valid YAML: {exc}') from None
    return drive_config_from_dict(data, str(path), joint_names)
