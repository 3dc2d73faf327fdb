"""The model's validity region (docs/model.md §9) and the diagnosis when a run leaves it.

Checked after every accepted integrator step:

* every state entry finite;
* contact: ``dn_i >= −delta_c`` (contact lost below);
* the flattened cap stays on the hemisphere: ``dn_i < a`` and
  ``|theta_p_i| + arccos(1 − dn_i/a) < 90°``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Optional

import numpy as np

from .fingertip import cap_edge_angle

# the stiff integrators to suggest after a failure: their records say (stiff_rank)
from .integrators import suitable_integrators
from .kinematics import DN1, DN2, TH, TH1, TH2
from .params import GripperParams

FINGERTIPS = ("right", "left")


@dataclass(frozen=True)
class Diagnosis:
    """Why a run stopped: what left which limit, when.

    Attributes
    ----------
    time_s : float
        Simulated time of the offending state, s.
    quantity : str
        ``"state"``, ``"dn"``, ``"cap_edge_angle"``, ``"integrator"``, ...
    fingertip : str or None
        ``"right"``/``"left"`` where one fingertip is concerned.
    value, limit : float or None
        The offending value and the limit it crossed (SI).
    message : str
        A sentence for the user.
    """

    time_s: float
    quantity: str
    fingertip: Optional[str]
    value: Optional[float]
    limit: Optional[float]
    message: str

    def to_json(self) -> dict:
        return asdict(self)

    def __str__(self) -> str:
        return f"t = {self.time_s:.6f} s: {self.message}"


class SimulationError(RuntimeError):
    """A run stopped outside the model's validity or by integrator failure.

    Attributes
    ----------
    diagnosis : Diagnosis
    partial : object
        What was computed up to the stop (a ``SimulationResult``), or None.
    """

    def __init__(self, diagnosis: Diagnosis, partial=None):
        self.diagnosis = diagnosis
        self.partial = partial
        super().__init__(str(diagnosis))


class StepSizeRefused(SimulationError, ValueError):
    """An explicit method's step is beyond its linear stability limit (refused input).

    A :class:`SimulationError` whose diagnosis has quantity ``"step_size"``
    (value: the step asked for, limit: the largest stable step, both s; the
    message: the stiffness estimate, the limiting eigenvalue and the time), and
    also a :class:`ValueError`, so that callers treating bad settings as
    refused input (the CLI: exit code 2) do so without a special case.
    """


def check_state(p: GripperParams, t: float, q9, y) -> Optional[Diagnosis]:
    """The first validity violation at (t, state), or None.

    Parameters
    ----------
    q9 : sequence of 9 floats
        Full coordinates.
    y : ndarray
        The integrated state (checked for finiteness as a whole).
    """
    if not np.all(np.isfinite(y)):
        bad = int(np.flatnonzero(~np.isfinite(y))[0])
        return Diagnosis(
            t,
            "state",
            None,
            float(y[bad]),
            None,
            f"state entry {bad} is {y[bad]} (not finite): the integration diverged",
        )
    thp = (q9[TH1] - q9[TH], q9[TH2] + q9[TH])
    for i, dn in enumerate((q9[DN1], q9[DN2])):
        tip = FINGERTIPS[i]
        if dn < -p.delta_c:
            return Diagnosis(
                t,
                "dn",
                tip,
                dn,
                -p.delta_c,
                f"contact lost at the {tip} fingertip: dn = {dn:.4e} m < "
                f"-delta_c = {-p.delta_c:.1e} m",
            )
        if dn >= p.a:
            return Diagnosis(
                t,
                "dn",
                tip,
                dn,
                p.a,
                f"{tip} fingertip deformation dn = {dn:.4e} m reached the radius a = {p.a} m",
            )
        cap = float(cap_edge_angle(dn, thp[i], p.a))
        if cap >= 0.5 * math.pi:
            return Diagnosis(
                t,
                "cap_edge_angle",
                tip,
                cap,
                0.5 * math.pi,
                f"{tip} fingertip |theta_p| + arccos(1 - dn/a) = "
                f"{math.degrees(cap):.3f} deg reached 90 deg "
                f"(theta_p = {math.degrees(thp[i]):.3f} deg, dn = {dn:.4e} m): "
                f"the closed forms of (M5) no longer hold",
            )
    return None


# ------------------------------------------------------------------ integrator failure
class NonFiniteWatch:
    """Wrap a right-hand side ``fun(t, y)``; remember its first non-finite evaluation.

    Implicit integrators evaluate the right-hand side at trial states that are
    never accepted; one beyond the model's validity (arccos of a cap beyond the
    hemisphere) gives NaN, and the integrator fails later, inside its linear
    algebra.  The watch keeps what went non-finite there, for the diagnosis.

    Attributes
    ----------
    first : tuple (t, y, ydot) or None
        The first evaluation whose input or output had a non-finite entry.
    """

    def __init__(self, fun):
        self.fun = fun
        self.first = None

    def __call__(self, t, y):
        out = self.fun(t, y)
        # the sums first (NaN and inf propagate; ~10x cheaper than isfinite on the
        # arrays, and this is every right-hand side call); an overflowing sum of
        # finite entries goes on to the exact test
        if (
            self.first is None
            and not math.isfinite(float(np.asarray(out).sum()) + float(np.asarray(y).sum()))
            and not (np.all(np.isfinite(out)) and np.all(np.isfinite(y)))
        ):
            self.first = (float(t), np.array(y, float), np.array(out, float))
        return out


def _non_finite(v, names, suffix=""):
    v = np.asarray(v, float)
    return [
        (names[i] if i < len(names) else f"[{i}]") + suffix for i in np.flatnonzero(~np.isfinite(v))
    ]


#: A deformation below this fraction of the radius counts as "about to open" when an
#: integrator fails: the pad's normal and tangential stiffnesses (∝ E·d_n) vanish there.
RELEASE_DN_FRACTION = 1e-3


def releasing_fingertip(p: GripperParams, q9) -> Optional[str]:
    """The fingertip whose contact is about to open (0 <= d_n < 1e-3 a), or None.

    With a tangential load on the object (gravity), the model holds it by friction
    without limit (docs/model.md §9): as d_n -> 0 the normal force goes to zero while the
    tangential one stays, the pad's tangential stiffness 2πE·d_n vanishes and d_t has
    to grow without bound -- the equations are singular there, and every integrator's
    step size collapses at the same time.
    """
    for i, dn in enumerate((q9[DN1], q9[DN2])):
        if -p.delta_c <= dn < RELEASE_DN_FRACTION * p.a:
            return FINGERTIPS[i]
    return None


def integrator_failure(
    name: str,
    t: float,
    reason: str,
    y=None,
    state_names=(),
    watch: Optional[NonFiniteWatch] = None,
    releasing: Optional[tuple] = None,
) -> Diagnosis:
    """The diagnosis of an integrator that failed (or went non-finite) at time ``t``.

    Quantity ``"integrator"``; the message names the integrator, the time, what
    went non-finite in ``y`` (by ``state_names`` where given, else by index) and
    the integrators to try instead (:func:`suitable_integrators`).  ``value``
    is the first non-finite entry of ``y``, if any.  Library messages are not
    repeated: ``reason`` is the package's own clause.

    Parameters
    ----------
    name : str
        The integrator that failed.
    t : float
        Simulated time of the failure, s (the last accepted step's end).
    reason : str
        What the integrator reported (one short clause, no library traceback).
    y : ndarray (ny,), optional
        The state at the failure (or the trial state that went non-finite).
    state_names : sequence of str, optional
        Names of the entries of ``y``.
    watch : NonFiniteWatch, optional
        The watched right-hand side: where ``y`` is finite, what went non-finite
        at a trial state.
    releasing : (fingertip, dn) or None
        A contact about to open at the failure (:func:`releasing_fingertip`): the
        model, not the integrator, is singular there; the message says so.
    """
    value, what = None, ""
    if y is not None and not np.all(np.isfinite(y)):
        bad = _non_finite(y, state_names)
        value = float(np.asarray(y, float)[~np.isfinite(np.asarray(y, float))][0])
        what = f"; non-finite in the state: {', '.join(bad)}"
    elif watch is not None and watch.first is not None:
        tw, yw, fw = watch.first
        bad = _non_finite(yw, state_names) or _non_finite(fw, state_names, " rate")
        what = (
            f"; a trial state at t = {tw:.6f} s gave non-finite "
            f"{', '.join(bad)} (it lies beyond the model's validity)"
        )
    alt = ", ".join(suitable_integrators(name))
    head = f"integrator {name} failed at t = {t:.6f} s: {reason}{what}. "
    if releasing is not None:
        tip, dn = releasing
        return Diagnosis(
            float(t),
            "integrator",
            tip,
            float(dn),
            None,
            head + f"The {tip} fingertip's contact is about to open (dn = "
            f"{dn:.3e} m) while it still carries the object: the normal force "
            f"and the pad's stiffness vanish, the friction the model assumes "
            f"grows without bound (no friction limit, docs/model.md §9) and the "
            f"equations are singular -- another integrator does not help "
            f"(measured: rodas4, bdf and lsoda stop at the same time); a real object "
            f"would slip out of the grasp",
        )
    return Diagnosis(
        float(t),
        "integrator",
        None,
        value,
        None,
        head + f"This is a numerical failure, not a property of the scene: "
        f"try another stiff integrator ({alt}) or a tighter rtol",
    )


# ------------------------------------------------------------------ tension
#: Scene-level tension policies (key ``validity.tension``).
TENSION_POLICIES = ("warn", "stop")


@dataclass(frozen=True)
class TensionPolicy:
    """When a tensile normal force counts, and what to do about it (docs/model.md §9).

    The model has no unilateral contact: with viscosity, λᴴᵢ turns negative
    (the fingertip pulls on the object) when a finger retracts fast, while
    d_n > 0.  A real fingertip would separate.  A normal force below
    ``−tolerance_N`` for longer than ``min_duration_s`` is reported: ``warn``
    flags the motion (``MotionSummary.tension``) and the run goes on,
    ``stop`` ends the run with a diagnosis (quantity ``"tension"``).

    The duration is measured on the output samples: each sample below the
    tolerance counts for one sample interval ``1/sample_rate_hz``, so the time
    resolution is the sampling's (the default 1 kHz resolves 1 ms).

    Attributes
    ----------
    policy : {"warn", "stop"}
    tolerance_N : float
        Tensile force below which a sample counts, N (> 0).
    min_duration_s : float
        A tension lasting longer than this is reported, s (>= 0).
    """

    policy: str = "warn"
    tolerance_N: float = 0.1
    min_duration_s: float = 0.5e-3

    def __post_init__(self):
        if self.policy not in TENSION_POLICIES:
            raise ValueError(
                f"policy = {self.policy!r}: must be one of {', '.join(TENSION_POLICIES)}"
            )
        if not (math.isfinite(self.tolerance_N) and self.tolerance_N > 0):
            raise ValueError(f"tolerance_N = {self.tolerance_N!r}: must be > 0")
        if not (math.isfinite(self.min_duration_s) and self.min_duration_s >= 0):
            raise ValueError(f"min_duration_s = {self.min_duration_s!r}: must be >= 0")


@dataclass(frozen=True)
class TensionEvent:
    """A tension of one fingertip: consecutive samples below the tolerance (SI)."""

    fingertip: str
    t_start_s: float  # first sample below −tolerance
    duration_s: float  # consecutive samples x sample interval
    min_force_N: float  # most tensile λᴴ in the stretch
    t_report_s: float  # when the duration first exceeded min_duration_s


def tension_event(t, lamH, policy: TensionPolicy, dt_sample: float) -> Optional[TensionEvent]:
    """The first tension longer than ``policy.min_duration_s``, or None.

    Parameters
    ----------
    t : ndarray (n,)
        Sample times, s.
    lamH : ndarray (n, 2)
        Normal forces λ1H, λ2H at those times, N.
    dt_sample : float
        The sample interval, s (a sample below the tolerance counts this long).
    """
    t = np.asarray(t, float)
    lamH = np.asarray(lamH, float).reshape(len(t), 2)
    first = None
    for i, tip in enumerate(FINGERTIPS):
        below = lamH[:, i] < -policy.tolerance_N
        if not below.any():
            continue
        # runs of consecutive samples below the tolerance
        edges = np.diff(np.r_[0, below.astype(np.int8), 0])
        starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        for s, e in zip(starts, ends):
            n_needed = int(math.floor(policy.min_duration_s / dt_sample + 1e-9)) + 1
            if e - s < n_needed:
                continue
            k = s + n_needed - 1  # the sample at which the duration exceeds it
            ev = TensionEvent(
                tip, float(t[s]), float((e - s) * dt_sample), float(lamH[s:e, i].min()), float(t[k])
            )
            if first is None or ev.t_report_s < first.t_report_s:
                first = ev
            break
    return first


def tension_diagnosis(ev: TensionEvent, policy: TensionPolicy) -> Diagnosis:
    """The diagnosis (quantity ``"tension"``) of a tension event."""
    return Diagnosis(
        ev.t_report_s,
        "tension",
        ev.fingertip,
        ev.min_force_N,
        -policy.tolerance_N,
        f"{ev.fingertip} fingertip pulls on the object: normal force down to "
        f"{ev.min_force_N:.3f} N, below -{policy.tolerance_N:g} N for "
        f"{ev.duration_s * 1e3:.3g} ms from t = {ev.t_start_s:.6f} s "
        f"(longer than {policy.min_duration_s * 1e3:g} ms): a real fingertip "
        f"would separate; the model has no unilateral contact (docs/model.md §9)",
    )


# ------------------------------------------------------------------ grasp loss
#: What a run does when the grasp fails (scene key ``validity.on_grasp_loss``).
GRASP_LOSS_POLICIES = ("stop", "release")

#: The floor of a scene without ``validity.floor_y_m``: this far below the object's held
#: start, m (the released object falls until it gets there).
DEFAULT_FLOOR_DROP_M = 0.1


@dataclass(frozen=True)
class GraspLossPolicy:
    """What counts as a grasp loss beyond §9, and what a run does at one.

    A grasp is lost where the paper's model stops holding while both pads
    press: a pad's contact opening (quantity ``"dn"`` below −δ_c, or a contact
    about to open that makes the equations singular, ``"integrator"`` with a
    fingertip), the cap edge (``"cap_edge_angle"``), a tension beyond its
    policy (``"tension"`` with ``validity.tension.policy: stop``) and, with
    ``mu`` set, friction demand ``|λN|/λH > mu`` (``"friction"``: the pad would
    slip, which the rolling constraint cannot represent).  ``stop`` ends the
    run there with the diagnosis (the paper's scope); ``release`` lets go of
    the object (:mod:`~soft_gripper.core.release`) and goes on.

    Attributes
    ----------
    on_grasp_loss : {"stop", "release"}
    mu : float or None
        Friction coefficient of the pads, dimensionless (> 0); None: no friction limit.
    floor_y_m : float or None
        Height of the floor the released object falls to, m (world y); None:
        :data:`DEFAULT_FLOOR_DROP_M` below the object's held start.
    """

    on_grasp_loss: str = "stop"
    mu: Optional[float] = None
    floor_y_m: Optional[float] = None

    def __post_init__(self):
        if self.on_grasp_loss not in GRASP_LOSS_POLICIES:
            raise ValueError(
                f"on_grasp_loss = {self.on_grasp_loss!r}: must be one of "
                f"{', '.join(GRASP_LOSS_POLICIES)}"
            )
        if self.mu is not None and not (math.isfinite(self.mu) and self.mu > 0):
            raise ValueError(f"mu = {self.mu!r}: must be > 0 (or absent: no friction limit)")
        if self.floor_y_m is not None and not math.isfinite(self.floor_y_m):
            raise ValueError(f"floor_y_m = {self.floor_y_m!r}: must be a finite height, m")


def is_grasp_loss(diag: Diagnosis) -> bool:
    """Whether ``diag`` is a grasp loss (see :class:`GraspLossPolicy`).

    The other diagnoses -- a non-finite state, a pad crushed to its radius, a refused
    step, an integrator failing away from a contact about to open -- say that something
    is numerically wrong, and always stop the run.
    """
    q = diag.quantity
    if q == "dn":
        return diag.value is not None and diag.value < 0  # opened, not crushed (>= a)
    if q == "integrator":
        return diag.fingertip is not None  # a contact about to open
    return q in ("cap_edge_angle", "tension", "friction")


def friction_ratio(lamH, lamN):
    """Friction demand ``|λN|/λH`` per pad (inf where λH <= 0); arrays of equal shape."""
    lamH, lamN = np.asarray(lamH, float), np.asarray(lamN, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(lamH > 0, np.abs(lamN) / lamH, np.inf)


def friction_diagnosis(t, lamH, lamN, mu: float) -> Optional[Diagnosis]:
    """The first sample whose friction demand exceeds ``mu`` (quantity ``"friction"``), or None.

    Parameters
    ----------
    t : ndarray (n,)
        Sample times, s.
    lamH, lamN : ndarray (n, 2)
        Normal and tangential contact forces of the pads (right, left), N.
    mu : float
        Friction coefficient.
    """
    ratio = friction_ratio(lamH, lamN).reshape(len(t), 2)
    # no tangential load demands no friction, also where the pad does not press (the
    # undeformed contact of a run's start)
    ratio = np.where(np.asarray(lamN, float).reshape(len(t), 2) == 0, 0.0, ratio)
    over = ratio > mu
    if not over.any():
        return None
    k = int(np.flatnonzero(over.any(axis=1))[0])
    i = int(np.argmax(ratio[k]))
    tip = FINGERTIPS[i]
    return Diagnosis(
        float(t[k]),
        "friction",
        tip,
        float(ratio[k, i]),
        float(mu),
        f"{tip} pad slips: friction demand |lamN|/lamH = {ratio[k, i]:.4g} "
        f"exceeds mu = {mu:g} (tangential {float(lamN[k][i]):.4g} N, normal "
        f"{float(lamH[k][i]):.4g} N); the rolling constraint cannot represent "
        f"sliding",
    )


def grasp_loss_cause(diag: Diagnosis) -> str:
    """A short clause naming the cause of a grasp loss (for diagnostics and tables)."""
    tip = diag.fingertip or "a"
    return {
        "dn": f"{tip} pad contact opened",
        "integrator": f"{tip} pad contact opened under load (the model is singular)",
        "cap_edge_angle": f"{tip} pad reached its cap edge",
        "tension": f"{tip} pad pulled on the object (tension)",
        "friction": f"{tip} pad slipped (friction demand beyond mu)",
    }.get(diag.quantity, diag.quantity)
