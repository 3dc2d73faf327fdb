"""The fittable parameters: one entry each, naming its scene key, bounds, unit and experiments.

A new identifiable parameter is one :class:`Fittable` in :data:`FITTABLE`.
The bounds are those of the parameter validation (:mod:`soft_gripper.core.params`
field metadata): an open lower bound ``> 0`` becomes ``lo_fraction`` of the
start value, because a least-squares iterate must stay strictly inside the
admissible set; an absent upper bound is infinite.

Experiments (docs/identification.md):

``static``
    settled windows (joints at rest for a dwell): the equilibrium at the
    recorded joint angles against the measured pose and the measured efforts
    (the holding torques);
``replay``
    the recorded run replayed through the scene's schedule (closed loop: the
    scene's PID drives the model's fingers), against the recorded joint
    angles, rates, efforts and the measured pose;
``prescribed``
    the object's motion with the recorded joint angles prescribed (fingers'
    dynamics off), against the measured pose (``identify(prescribed=True)``);
``press``
    a fingertip-press table (θ_p, d, force: the Fig. 7 experiment);
``actuator``
    the measured joint efforts against the commanded torques (effort = k·command).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

from ..core.params import GripperParams

__all__ = ['Fittable', 'FITTABLE', 'UnknownParameter', 'resolve', 'fittable_names']

#: where an open lower bound ``> lo`` is placed, relative to the start value
LO_FRACTION = 1e-3


@dataclass(frozen=True)
class Fittable:
    """One identifiable parameter.

    Attributes
    ----------
    name : str
        Dotted name (``gripper.E``); for a scene parameter, its scene key.
    short : str
        What ``--fit`` also accepts (``E``).
    unit : str
    experiments : tuple of str
        Experiments whose residuals depend on it (``static``, ``replay``, ``press``).
    excite : str
        The motion to record that identifies it (said when it is not identifiable).
    scene_key : str or None
        ``section.field`` in a scene file; None for a measurement-model
        parameter (an encoder offset), which is reported but not written.
    lo, hi : float or None
        Validation bounds (None: none); ``lo_open`` for ``> lo``.
    display_scale, display_unit : float, str
        How the human table prints it (value × scale, in display_unit).
    """

    name: str
    short: str
    unit: str
    experiments: Tuple[str, ...]
    excite: str
    scene_key: Optional[str] = None
    lo: Optional[float] = None
    hi: Optional[float] = None
    lo_open: bool = True
    display_scale: float = 1.0
    display_unit: str = ''
    #: identifiable when the 95 % half-width is below this (parameter units); None: below
    #: 50 % of the value (a relative test means nothing for an offset that may be 0)
    ident_abs: Optional[float] = None
    #: scale of the optimiser's variable when the start value is 0 (parameter units)
    typical: float = 1.0
    #: start value of a measurement-model parameter (no scene key): 0 for an offset
    default: float = 0.0

    def scale(self, start: float) -> float:
        return abs(start) if start != 0 else self.typical

    def bounds(self, start: float) -> Tuple[float, float]:
        """(lo, hi) for the optimiser, given the start value."""
        lo = -math.inf if self.lo is None else float(self.lo)
        if self.lo is not None and self.lo_open:
            lo = max(lo, self.lo + LO_FRACTION * abs(start)) if start > self.lo else lo
        hi = math.inf if self.hi is None else float(self.hi)
        return lo, hi


def _gripper(
    field_name: str, short: str, experiments, excite, scale=1.0, unit_shown='', typical=1.0
):
    """A :class:`GripperParams` field as a :class:`Fittable`, bounds from its metadata
    (``typical``: the optimiser's scale when the start value is 0)."""
    meta = {f.name: f.metadata for f in dataclasses.fields(GripperParams)}[field_name]
    return Fittable(
        f'gripper.{field_name}',
        short,
        meta['unit'],
        tuple(experiments),
        excite,
        f'gripper.{field_name}',
        meta['lo'],
        meta['hi'],
        meta['lo_open'],
        scale,
        unit_shown or meta['unit'],
        typical=typical,
    )


_HOLD = (
    'settled holds at several set-points with different squeezes (record >= 0.3 s '
    'at rest after each motion, effort on /joint_states)'
)


_FRICTION_MOTION = (
    'joint motions under the PID at several speeds, slow and fast, in both directions '
    '(effort and joint rates on /joint_states)'
)


def _joint_offset(side: str) -> Fittable:
    """The encoder zero offset of one finger, rad (``side``: ``'right'`` or ``'left'``)."""
    return Fittable(
        f'joint_offset.{side}',
        f'offset_{side}',
        'rad',
        ('static',),
        _HOLD + ' (the offset shifts pose and holding torque in a way E does not)',
        None,
        None,
        None,
        display_scale=180.0 / math.pi,
        display_unit='deg',
        ident_abs=math.radians(0.1),
        typical=math.radians(1.0),
    )


def _torque_constant(side: str) -> Fittable:
    """The torque constant of one joint's actuator: measured effort = k · commanded torque."""
    excite = (
        '/effort_controller/commands beside the efforts on /joint_states, over motions and '
        'holds with different torques'
    )
    # not a scene key (the pinch model takes the delivered torque): reported only
    return Fittable(
        f'actuator.k_{side}', f'k_{side}', '1', ('actuator',), excite, lo=0.0, default=1.0
    )


FITTABLE: Tuple[Fittable, ...] = (
    _gripper(
        'E',
        'E',
        ('static', 'replay', 'prescribed', 'press'),
        _HOLD + ', or a fingertip-press table',
        1e-3,
        'kPa',
    ),
    _gripper(
        'c_n',
        'c_n',
        ('replay', 'prescribed'),
        'fast squeezing motions (set-point steps that change the fingertip deformation '
        'quickly), with the object pose measured at >= 200 Hz',
    ),
    _gripper(
        'c_t',
        'c_t',
        ('replay', 'prescribed'),
        'fast asymmetric motions that roll the object (steps between set-points like '
        '[20, -10] and [-10, 20] deg), with the object pose measured at >= 200 Hz',
    ),
    _gripper(
        'W_obj',
        'W_obj',
        ('static',),
        _HOLD + ' and the measured object pose (the width moves the pose and the squeeze together)',
        1e3,
        'mm',
    ),
    _gripper(
        'I_f',
        'I_f',
        ('replay',),
        'set-point steps under the PID (the fingers\' acceleration; '
        'effort and joint rates on /joint_states); gripper_sim\'s actuator_inertia adds '
        'to it',
        1e6,
        'kg*mm^2',
    ),
    # joint friction (docs/model.md M10'): the closed-loop replay only -- with the joint
    # angles prescribed the friction changes no recorded channel the model compares
    _gripper(
        'b_joint',
        'b_joint',
        ('replay',),
        _FRICTION_MOTION + ' (viscous: the friction grows with the joint rate)',
        1e3,
        'mN*m*s/rad',
        typical=0.1,
    ),
    _gripper(
        'tau_c',
        'tau_c',
        ('replay',),
        _FRICTION_MOTION + ' (Coulomb: the same friction at every rate, its sign the motion\'s)',
        1e3,
        'mN*m',
        typical=0.05,
    ),
    *(_joint_offset(side) for side in ('right', 'left')),
    *(_torque_constant(side) for side in ('right', 'left')),
)
_BY_NAME = {p.name: p for p in FITTABLE}
_BY_SHORT = {p.short: p for p in FITTABLE}
#: ``--fit offsets`` asks for both encoder offsets
_GROUPS = {
    'offsets': ('joint_offset.right', 'joint_offset.left'),
    'torque_constants': ('actuator.k_right', 'actuator.k_left'),
}


class UnknownParameter(ValueError):
    """A requested parameter is not fittable; the message lists the fittable ones."""


def fittable_names() -> str:
    return (
        ', '.join(f'{p.name} ({p.short})' for p in FITTABLE)
        + ', offsets (both offsets), torque_constants (both)'
    )


def resolve(names: Sequence[str]) -> Tuple[Fittable, ...]:
    """The :class:`Fittable` of each requested name (dotted or short), in order, once each.

    Raises
    ------
    UnknownParameter
        Naming the unknown name and listing the fittable ones.
    """
    out = []
    for raw in names:
        n = raw.strip()
        if not n:
            continue
        for m in _GROUPS.get(n, (n,)):
            p = _BY_NAME.get(m) or _BY_SHORT.get(m)
            if p is None:
                raise UnknownParameter(
                    f'{raw!r} is not a fittable parameter; fittable: {fittable_names()}'
                )
            if p not in out:
                out.append(p)
    if not out:
        raise UnknownParameter(f'no parameter to fit; fittable: {fittable_names()}')
    return tuple(out)
