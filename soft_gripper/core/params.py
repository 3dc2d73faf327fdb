"""Frozen, validated model parameters (docs/model.md §1, Table I of the paper).

Every field carries its unit and its admissible range in the dataclass field
metadata; :func:`validate` checks them when an instance is built, so an
instance that exists is physically meaningful.  Parameters never change
during a run: state lives in arrays (see :mod:`soft_gripper.core.dynamics`).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Mapping


class ParameterError(ValueError):
    """A parameter is missing, unknown, of the wrong type or out of range.

    Attributes
    ----------
    key : str
        Dotted name of the offending parameter (``"gripper.E"``).
    value : object
        The rejected value.
    """

    def __init__(self, key: str, value: Any, reason: str):
        self.key = key
        self.value = value
        self.reason = reason
        super().__init__(f"{key} = {value!r}: {reason}")


def _p(
    default: float,
    unit: str,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = True,
    doc: str = "",
) -> Any:
    """A float field with unit and bounds (open below unless ``lo_open=False``)."""
    return field(
        default=default, metadata={"unit": unit, "lo": lo, "hi": hi, "lo_open": lo_open, "doc": doc}
    )


def validate(obj: Any, prefix: str = "") -> None:
    """Check every float field of a parameter dataclass against its bounds.

    Raises
    ------
    ParameterError
        Naming the field, its value and the violated bound.
    """
    for f in dataclasses.fields(obj):
        meta = f.metadata
        if "unit" not in meta:
            continue
        v = getattr(obj, f.name)
        key = f"{prefix}{f.name}"
        if meta["unit"] is None:  # a switch
            if not isinstance(v, bool):
                raise ParameterError(key, v, "must be true or false")
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ParameterError(key, v, f"must be a number in {meta['unit']}")
        if not math.isfinite(v) and not (meta.get("inf_ok") and v == math.inf):
            raise ParameterError(
                key, v, "must be finite" if not meta.get("inf_ok") else "must be a number or inf"
            )
        lo, hi = meta["lo"], meta["hi"]
        if lo is not None:
            if meta["lo_open"] and not v > lo:
                raise ParameterError(key, v, f"must be > {lo} {meta['unit']}")
            if not meta["lo_open"] and not v >= lo:
                raise ParameterError(key, v, f"must be >= {lo} {meta['unit']}")
        if hi is not None and not v <= hi:
            raise ParameterError(key, v, f"must be <= {hi} {meta['unit']}")


def from_mapping(cls: type, data: Mapping[str, Any], prefix: str = ""):
    """Build ``cls`` from a mapping, refusing unknown keys by name."""
    names = {f.name for f in dataclasses.fields(cls)}
    for k in data:
        if k not in names:
            raise ParameterError(
                f"{prefix}{k}", data[k], f"unknown key (known: {', '.join(sorted(names))})"
            )
    obj = cls(
        **{
            k: (float(v) if isinstance(v, int) and not isinstance(v, bool) else v)
            for k, v in data.items()
        }
    )
    return obj


@dataclass(frozen=True)
class GripperParams:
    """Physical parameters of the pinch (docs/model.md §1; defaults: paper Table I).

    All values SI.  Bounds are physical (positive moduli, masses, lengths) plus
    the geometric requirement that the object fits between the undeformed
    fingertips (``a < W_obj`` is not required, but ``W_obj/2 + a <= W_fi``
    keeps the fingers outside the object at zero joint angle).
    """

    a: float = _p(0.020, "m", 0.0, doc="fingertip radius")
    E: float = _p(0.232e6, "Pa", 0.0, doc="Young's modulus of the pad")
    c_n: float = _p(300.0, "N*s/m", 0.0, lo_open=False, doc="normal viscous modulus")
    c_t: float = _p(300.0, "N*s/m", 0.0, lo_open=False, doc="tangential viscous modulus")
    L: float = _p(0.0762, "m", 0.0, doc="joint to fingertip centre along the finger")
    d_fi: float = _p(0.004, "m", 0.0, lo_open=False, doc="finger thickness offset")
    W_fi: float = _p(0.0485, "m", 0.0, doc="half the joint separation")
    W_obj: float = _p(0.049, "m", 0.0, doc="object width")
    m: float = _p(0.3, "kg", 0.0, doc="object mass")
    I_obj: float = _p(125e-6, "kg*m^2", 0.0, doc="object inertia about its centre")
    I_f: float = _p(125e-6, "kg*m^2", 0.0, doc="finger inertia about its joint")
    # joint friction (docs/model.md M10', core/joint_friction.py): one value for both
    # joints, as I_f; zero (the paper's model) computes nothing
    b_joint: float = _p(
        0.0, "N*m*s/rad", 0.0, lo_open=False, doc="viscous joint friction (both joints)"
    )
    tau_c: float = _p(0.0, "N*m", 0.0, lo_open=False, doc="Coulomb joint friction (both joints)")
    v_eps: float = _p(
        0.01, "rad/s", 0.0, doc="joint rate of the Coulomb friction's tanh regularisation"
    )
    alpha: float = _p(20000.0, "1/s", 0.0, doc="holonomic Baumgarte gain (M12)")
    beta: float = _p(10000.0, "1/s", 0.0, doc="rolling Baumgarte gain (M12)")
    g: float = _p(9.81, "m/s^2", 0.0, lo_open=False, doc="gravity")
    delta_c: float = _p(1e-6, "m", 0.0, doc="contact-lost threshold (docs/model.md §9)")

    @property
    def has_joint_friction(self) -> bool:
        """Viscous or Coulomb joint friction is present (else no friction is computed)."""
        return self.b_joint != 0.0 or self.tau_c != 0.0

    def __post_init__(self) -> None:
        validate(self, "gripper.")
        if self.a >= self.W_obj:
            raise ParameterError(
                "gripper.a",
                self.a,
                f"fingertip radius must be smaller than the object width W_obj = {self.W_obj} m",
            )
        gap = self.W_fi - self.d_fi - self.W_obj / 2
        if gap <= 0:
            raise ParameterError(
                "gripper.W_obj",
                self.W_obj,
                f"object wider than the space between the finger plates "
                f"(W_fi - d_fi = {self.W_fi - self.d_fi} m)",
            )


def _gain(default: Any, unit: str | None, doc: str, *, positive: bool = False) -> Any:
    """A PID field: unit (``None``: a switch), bounds (``>= 0`` finite, or ``positive``:
    ``> 0`` and ``inf`` meaning none) and the doc the ROS parameter descriptions use."""
    return field(
        default=default,
        metadata={
            "unit": unit,
            "lo": 0.0,
            "hi": None,
            "lo_open": positive,
            "inf_ok": positive,
            "doc": doc,
        },
    )


@dataclass(frozen=True)
class PidGains:
    """Gains and limits of the PID law (docs/model.md M15; defaults: the paper's).

    One vocabulary from the ROS parameter to the law (control_toolbox's):
    ``gains.<joint>.<field>`` of ``pid_controller``, the scene's ``pid:``
    keys and the arguments of :func:`soft_gripper.core.pid.pid_output` are
    these field names. ``u_clamp`` saturates the output (``inf``: none);
    ``i_clamp`` clamps the integral state (``inf``: none). Anti-windup by
    conditional integration is on when ``antiwindup`` is true: the integral
    stops growing while the output is saturated in the direction of the error.
    Each field's metadata (unit, bounds, doc) is the one definition the node's
    parameter descriptors are derived from; :func:`validate` the one check.
    """

    p: float = _gain(300.0, "N*m/rad", "proportional gain K_P")
    i: float = _gain(0.1, "N*m/(rad*s)", "integral gain K_I")
    d: float = _gain(14.0, "N*m*s/rad", "derivative gain K_D (on the measured rate)")
    i_clamp: float = _gain(math.inf, "rad*s", "integral clamp |z|", positive=True)
    u_clamp: float = _gain(math.inf, "N*m", "output limit |u|", positive=True)
    antiwindup: bool = _gain(
        False, None, "anti-windup (the integral stops growing while the output is clamped)"
    )

    def __post_init__(self) -> None:
        validate(self, "pid.")


#: The scene keys of the PID before it took the ROS parameters' names: read as the new
#: key with a one-line warning (a scene file written before still runs; it says what to
#: rename), see :func:`pid_gains_from_mapping`.
PID_RENAMED = {
    "kp": "p",
    "ki": "i",
    "kd": "d",
    "u_max": "u_clamp",
    "i_max": "i_clamp",
    "anti_windup": "antiwindup",
}


def pid_gains_from_mapping(
    data: Mapping[str, Any], prefix: str = "pid.", source: str = ""
) -> "PidGains":
    """:class:`PidGains` from a scene's ``pid:`` mapping; old key names warn once each.

    Raises
    ------
    ParameterError
        An unknown key, an old and a new name of one field, or a value out of range.
    """
    out = {}
    for k, v in data.items():
        new = PID_RENAMED.get(k)
        if new is not None:
            if new in data:
                raise ParameterError(
                    f"{prefix}{k}", v, f"given twice, as {k} and as {new} (keep {new})"
                )
            warnings.warn(
                f"{source + ': ' if source else ''}{prefix}{k} is now {prefix}{new} "
                f"(the name of the ROS parameter gains.<joint>.{new}); read as "
                f"{new}: rename it",
                FutureWarning,
                stacklevel=2,
            )
            k = new
        out[k] = v
    return from_mapping(PidGains, out, prefix)


FINGERTIP_MODELS = ("parallel", "radial")
TANGENTIAL_COUPLINGS = {"corrected": -1.0, "as_printed": +1.0}
ROLLING_STABILISATIONS = ("velocity", "position")


@dataclass(frozen=True)
class Effects:
    """Which physical effects a scene asks for (issue #2, item 5).

    An effect that is off is not computed: its coordinates are absent from
    the integrated state and its terms from the right-hand side.

    Attributes
    ----------
    gravity : bool
        ``m g y`` in U (M7).
    tangential_deformation : bool
        d_t coordinates and U_tan (M5).  Always off for the radial model.
    viscosity : bool
        Rayleigh dissipation (M9).
    finger_dynamics : bool
        True: θ₁, θ₂ are dynamic under joint torque (M8, M10).  False: the
        joint angles are prescribed functions of time.
    controller : str
        ``"pid"`` or ``"none"`` (torques then come from outside).
    external_force : bool
        Q of (M10) from the scene's force schedule.
    fingertip_model : str
        ``"parallel"`` (M5) or ``"radial"`` (M6).
    tangential_coupling : str
        ``"corrected"`` (σ = −1) or ``"as_printed"`` (σ = +1), docs/model.md M5.
    rolling_stabilisation : str
        ``"velocity"`` (the paper's, M12) or ``"position"`` (M14 option).
    """

    gravity: bool = True
    tangential_deformation: bool = True
    viscosity: bool = True
    finger_dynamics: bool = True
    controller: str = "pid"
    external_force: bool = False
    fingertip_model: str = "parallel"
    tangential_coupling: str = "corrected"
    rolling_stabilisation: str = "velocity"

    def __post_init__(self) -> None:
        for name in (
            "gravity",
            "tangential_deformation",
            "viscosity",
            "finger_dynamics",
            "external_force",
        ):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(
                    f"effects.{name}", getattr(self, name), "must be true or false"
                )
        choices = {
            "controller": ("pid", "none"),
            "fingertip_model": FINGERTIP_MODELS,
            "tangential_coupling": tuple(TANGENTIAL_COUPLINGS),
            "rolling_stabilisation": ROLLING_STABILISATIONS,
        }
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise ParameterError(
                    f"effects.{name}", getattr(self, name), f"must be one of {', '.join(allowed)}"
                )
        if self.controller == "pid" and not self.finger_dynamics:
            raise ParameterError(
                "effects.controller",
                self.controller,
                "a PID needs finger_dynamics: true (prescribed fingers take "
                "no torque); use controller: none",
            )

    @property
    def has_dt(self) -> bool:
        """Whether the tangential deformation coordinates exist."""
        return self.tangential_deformation and self.fingertip_model == "parallel"

    @property
    def sigma(self) -> float:
        """Sign of the tangential coupling term of (M5)."""
        return TANGENTIAL_COUPLINGS[self.tangential_coupling]
