"""The CiA 402 power state machine: :func:`decode_statusword` (statusword 0x6041 ->
:class:`State`), the controlword 0x6040 commands, and :func:`enable_step` (the next
command on the way to *Operation enabled*).

CiA 402 numbers states and transitions as in its state diagram (transitions 0-16); the
docstrings below cite them.
"""

from __future__ import annotations

import enum
from typing import Optional

__all__ = [
    'State',
    'STATE_STATUSWORDS',
    'SW_VOLTAGE_ENABLED',
    'SW_WARNING',
    'SW_REMOTE',
    'SW_TARGET_REACHED',
    'SW_INTERNAL_LIMIT',
    'decode_statusword',
    'CW_SHUTDOWN',
    'CW_SWITCH_ON',
    'CW_ENABLE_OPERATION',
    'CW_DISABLE_VOLTAGE',
    'CW_QUICK_STOP',
    'CW_FAULT_RESET',
    'enable_step',
]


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
    raise ValueError(
        f'statusword 0x{sw:04X} matches no CiA 402 state (bits 0-3, 5, 6 = 0x{sw & 0x6F:02X})'
    )


# controlword 0x6040 commands (bits 0-3 and 7; CiA 402 "device control commands")
CW_SHUTDOWN = 0x0006  #: transitions 2, 6, 8
CW_SWITCH_ON = 0x0007  #: transition 3 (and 5: disable operation)
CW_ENABLE_OPERATION = 0x000F  #: transitions 4, 16
CW_DISABLE_VOLTAGE = 0x0000  #: transitions 7, 9, 10, 12
CW_QUICK_STOP = 0x0002  #: transitions 7, 10, 11
CW_FAULT_RESET = 0x0080  #: transition 15, on the rising edge of bit 7


def enable_step(state: State, allow_fault_reset: bool) -> Optional[int]:
    """The controlword that moves ``state`` one step towards *Operation enabled*.

    fault reset (15) → shutdown (2) → switch on (3) → enable operation (4);
    ``None`` when already enabled, or in *Fault* without ``allow_fault_reset``,
    or in a state the drive leaves by itself (0, 1, 13, 14: wait).
    """
    if state is State.FAULT:
        return CW_FAULT_RESET if allow_fault_reset else None
    return {
        State.SWITCH_ON_DISABLED: CW_SHUTDOWN,
        State.READY_TO_SWITCH_ON: CW_SWITCH_ON,
        State.SWITCHED_ON: CW_ENABLE_OPERATION,
        State.QUICK_STOP_ACTIVE: CW_DISABLE_VOLTAGE,
    }.get(state)
