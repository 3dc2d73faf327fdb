"""Scenes: parameters + initial state + schedule + effects, built from a plain dict.

A scene is what a run needs and nothing else; YAML parsing lives in
:mod:`soft_gripper.io.scene_files`, which calls :func:`scene_from_dict`.
Every key is checked: an unknown key, a missing value, a non-physical number
or an angle outside the joint limits raises :class:`SceneError` naming the
source, the key and the value, before anything runs.

Keys (SI; degrees only in keys ending ``_deg``)::

    name: str                      kind: pinch | fingertip_press
    description: str
    gripper: {a, E, c_n, ...}      overrides of Table I (GripperParams)
    pid: {p, i, d, i_clamp, u_clamp, antiwindup}   (PidGains; the old kp, ki, kd,
                                   u_max, i_max, anti_windup warn and are read)
    effects: {gravity, tangential_deformation, viscosity, finger_dynamics,
              controller, external_force, fingertip_model, tangential_coupling,
              rolling_stabilisation}
    joint_limits_deg: [lo, hi]     default [-30, 30]
    initial_state: {x, y, theta_deg, theta1_deg, theta2_deg}
                                   default: the undeformed contact of this
                                   scene's geometry (:func:`undeformed_contact`;
                                   Fig. 9(a) for Table I); the deformations
                                   follow from (M3), d_t = 0, κ from (M4′) there
    initial_state: grasp           or {grasp_deg: [θ1, θ2]}: start from the held
                                   static equilibrium (§8) at the first motion's
                                   set-point (or the given angles), fingers
                                   pressed in, at rest; κ stays that of the
                                   undeformed contact
    schedule:
      hold_s: 1.0                  default duration of each motion
      ramp_s: 0.3                  prescribed fingers: minimum-jerk ramp time
      motions_deg: [[θ1, θ2], ...] or [{theta_deg: [θ1, θ2], hold_s: t,
                                        torque_Nm: [u1, u2]}, ...]
    external_force: [{t_start_s, t_end_s, force_N: [Fx, Fy], point_m: [rx, ry]}]
    integrator: {name, rtol, atol, step_s}
                                   name default rodas4 (DEFAULT_INTEGRATOR)
    output: {sample_rate_hz}
    validity: {tension: {policy: warn | stop, tolerance_N: 0.1, min_duration_s: 0.5e-3}}
                                   what a tensile normal force does (docs/model.md §9;
                                   :class:`~soft_gripper.core.validity.TensionPolicy`)
    validity: {on_grasp_loss: stop | release, mu: 0.8, floor_y_m: -0.02}
                                   what a grasp loss does (default stop), the pads'
                                   friction coefficient (optional; |lamN|/lamH > mu is a
                                   grasp loss) and the floor a released object falls to,
                                   m (default 0.1 m below its start;
                                   :class:`~soft_gripper.core.validity.GraspLossPolicy`)
    press: {d_m: [...], theta_p_deg: [...]}     (kind: fingertip_press)
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, Mapping, Optional

import numpy as np

from .integrators import DEFAULT_INTEGRATOR, check_name
from .joint_motion import JointSchedule
from .kinematics import (
    DN1,
    DN2,
    TH1,
    TH2,
    constraints,
    coordinates,
    fingertip_centres,
    kappa_from_state,
)
from .params import (
    Effects,
    GripperParams,
    ParameterError,
    PidGains,
    from_mapping,
    pid_gains_from_mapping,
)
from .validity import GRASP_LOSS_POLICIES, TENSION_POLICIES, GraspLossPolicy, TensionPolicy

TABLE2_DEG = ((6, 6), (20, -10), (-2, 13), (-10, 20), (-7, 17), (17, -7), (-15, 25), (5, 5))
DEFAULT_JOINT_LIMITS_DEG = (-30.0, 30.0)


class SceneError(ValueError):
    """A scene is refused: ``source: key = value: reason``."""

    def __init__(self, source: str, key: str, value: Any, reason: str):
        self.source, self.key, self.value, self.reason = source, key, value, reason
        super().__init__(f"{source}: {key} = {value!r}: {reason}")


@dataclass(frozen=True)
class Motion:
    """One scheduled motion: set-point (rad) held for ``duration_s``."""

    theta_d: tuple
    duration_s: float
    torque: tuple = (0.0, 0.0)


@dataclass(frozen=True)
class ForcePulse:
    """External force F (N) at body point r (m, object frame) on [t_start, t_end)."""

    t_start_s: float
    t_end_s: float
    force: tuple
    point: tuple


@dataclass(frozen=True)
class IntegratorSettings:
    name: str = DEFAULT_INTEGRATOR
    rtol: Optional[float] = None
    atol: Optional[float] = None
    step_s: Optional[float] = None


@dataclass(frozen=True)
class Scene:
    """Everything a run needs (see the module docstring for the keys)."""

    name: str = "table2"
    kind: str = "pinch"
    description: str = ""
    source: str = "<defaults>"
    gripper: GripperParams = GripperParams()
    pid: PidGains = PidGains()
    effects: Effects = Effects()
    joint_limits: tuple = tuple(math.radians(v) for v in DEFAULT_JOINT_LIMITS_DEG)
    initial_pose: tuple = (0.0, 0.0762, 0.0)
    initial_joints: tuple = (0.0, 0.0)
    #: (θ₁, θ₂), rad: start from the static grasp at these joint angles
    #: (``initial_state: grasp``); None starts from the contact state above
    initial_grasp: Optional[tuple] = None
    motions: tuple = tuple(Motion(tuple(math.radians(v) for v in m), 1.0) for m in TABLE2_DEG)
    ramp_s: float = 0.3
    forces: tuple = ()
    integrator: IntegratorSettings = IntegratorSettings()
    sample_rate_hz: float = 1000.0
    press_d: tuple = ()
    press_theta_p: tuple = ()
    tension: TensionPolicy = TensionPolicy()
    #: what a grasp loss does (stop / release), the pads' friction limit, the floor
    grasp_loss: GraspLossPolicy = GraspLossPolicy()

    @property
    def duration_s(self) -> float:
        return float(sum(m.duration_s for m in self.motions))

    def contact_q(self) -> np.ndarray:
        """Coordinates of the contact state (9,): pose and joints of
        ``initial_state``, deformations from (M3), d_t = 0."""
        q = coordinates(self.initial_pose, self.initial_joints)
        C, _, _, _ = constraints(self.gripper, q, [0.0] * 9)
        q[DN1], q[DN2] = -C[0], -C[1]
        return q

    def initial_q(self) -> np.ndarray:
        """Full initial coordinates (9,): the contact state, or the held grasp.

        With :attr:`initial_grasp`, the static equilibrium (docs/model.md §8) at
        those joint angles under this scene's contact constants.

        Raises
        ------
        NoEquilibrium
            There is no stable grasp at :attr:`initial_grasp` (a scene built
            by :func:`scene_from_dict` has been checked for this already).
        """
        if self.initial_grasp is None:
            return self.contact_q()
        return np.array(
            _grasp_q(
                self.gripper,
                self.effects,
                self.kappa(),
                tuple(self.initial_pose),
                tuple(self.initial_grasp),
            )
        )

    def initial_joint_angles(self) -> tuple:
        """θ₁, θ₂ of the initial state, rad."""
        q = self.initial_q()
        return float(q[TH1]), float(q[TH2])

    def kappa(self) -> tuple:
        """Contact constants at the contact state (docs/model.md §6)."""
        return kappa_from_state(self.gripper, self.contact_q())

    def motion_starts(self) -> np.ndarray:
        """Start time of each motion, s, shape (n_motions,)."""
        return np.concatenate([[0.0], np.cumsum([m.duration_s for m in self.motions])[:-1]])

    @functools.cached_property
    def joint_schedule(self) -> JointSchedule:
        """The prescribed joint motion: a minimum-jerk ramp per motion
        (:mod:`~soft_gripper.core.joint_motion`, the law's one source).

        Each motion starts a ramp of ``min(ramp_s, hold)`` from the previous
        set-point (the initial joint angles for the first) to its own, then
        holds it.  Built once per scene (scenes are immutable).
        """
        starts = self.motion_starts()
        goal = np.array([m.theta_d for m in self.motions], float).reshape(-1, 2)
        start = np.vstack([np.asarray(self.initial_joint_angles(), float)[None, :], goal[:-1]])
        ramp = np.array([min(self.ramp_s, m.duration_s) for m in self.motions], float)
        return JointSchedule(starts, ramp, start, goal)

    def joint_motion(self, t: float):
        """Prescribed joint motion at t: ``(th1, th2, w1, w2, acc1, acc2)``
        (:attr:`joint_schedule` at t)."""
        return self.joint_schedule(t)

    def force_at(self, t: float):
        """(force (2,), point (2,)) active at t (the sum of active pulses)."""
        F = np.zeros(2)
        r = np.zeros(2)
        for pulse in self.forces:
            if pulse.t_start_s <= t < pulse.t_end_s:
                F += pulse.force
                r = np.asarray(pulse.point, float)
        return F, r

    def breakpoints(self) -> list:
        """Times where the inputs jump: motion starts and force on/off, sorted."""
        pts = set(float(v) for v in self.motion_starts())
        for pulse in self.forces:
            pts.update((pulse.t_start_s, pulse.t_end_s))
        end = self.duration_s
        pts.add(end)
        return sorted(p for p in pts if 0.0 <= p <= end)


def undeformed_contact(p: GripperParams) -> tuple:
    """Joint angle θc (rad, both fingers) and object height y (m) of first contact.

    With the object centred and upright (x = 0, θ = 0) and both fingers at
    θc, each fingertip touches its face without deformation (dn = 0 in M3)::

        W_fi − L sin θc − d_fi cos θc = a + W_obj / 2
        ⇔  R sin(θc + φ) = W_fi − a − W_obj / 2,   R = hypot(L, d_fi), φ = atan2(d_fi, L)

    and the object's centre is level with the fingertip centres,
    y = L cos θc − d_fi sin θc.  Table I gives θc = 0, y = L (Fig. 9(a)).

    Raises
    ------
    ValueError
        The fingers cannot reach the object (|W_fi − a − W_obj/2| > R).
    """
    R, phi = math.hypot(p.L, p.d_fi), math.atan2(p.d_fi, p.L)
    k = (p.W_fi - p.a - 0.5 * p.W_obj) / R
    if abs(k) > 1.0:
        raise ValueError(
            f"no joint angle brings the fingertips to the object: "
            f"W_fi - a - W_obj/2 = {k * R:.4e} m exceeds hypot(L, d_fi) = {R:.4e} m"
        )
    th = math.asin(k) - phi
    return th, p.L * math.cos(th) - p.d_fi * math.sin(th)


@functools.lru_cache(maxsize=64)
def _grasp_q(gripper, effects, kappa, pose0, angles) -> tuple:
    """Coordinates (9,) of the static grasp at ``angles`` (cached: scenes are immutable)."""
    from .equilibrium import EquilibriumSolver, NoEquilibrium

    solver = EquilibriumSolver(gripper, effects, kappa, initial_pose=pose0)
    r = solver.solve(*angles)
    if not r.is_grasp:
        raise NoEquilibrium(
            angles[0], angles[1], "stability", f"the equilibrium is a {r.stability}, not a grasp"
        )
    dt = r.dt if effects.has_dt else (0.0, 0.0)
    q = coordinates((r.x, r.y, r.theta), angles, r.dn, dt)
    return tuple(float(v) for v in q)


# ------------------------------------------------------------------ building
_TOP_KEYS = {
    "name",
    "kind",
    "description",
    "gripper",
    "pid",
    "effects",
    "joint_limits_deg",
    "initial_state",
    "schedule",
    "external_force",
    "integrator",
    "output",
    "press",
    "validity",
}


def _grasp_loss(source, val) -> GraspLossPolicy:
    """``validity.on_grasp_loss``, ``validity.mu`` and ``validity.floor_y_m``."""
    on = val.get("on_grasp_loss", GraspLossPolicy.on_grasp_loss)
    if on not in GRASP_LOSS_POLICIES:
        raise SceneError(
            source, "validity.on_grasp_loss", on, f"must be one of {', '.join(GRASP_LOSS_POLICIES)}"
        )
    mu = val.get("mu")
    floor = val.get("floor_y_m")
    return GraspLossPolicy(
        on,
        None if mu is None else _num(source, "validity.mu", mu, positive=True),
        None if floor is None else _num(source, "validity.floor_y_m", floor),
    )


def _num(source, key, v, *, positive=False, nonneg=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise SceneError(source, key, v, "must be a finite number")
    if positive and not v > 0:
        raise SceneError(source, key, v, "must be > 0")
    if nonneg and v < 0:
        raise SceneError(source, key, v, "must be >= 0")
    return float(v)


def _pair(source, key, v):
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise SceneError(source, key, v, "must be a list of two numbers")
    return tuple(_num(source, f"{key}[{i}]", x) for i, x in enumerate(v))


def _mapping(source, key, v):
    if v is None:
        return {}
    if not isinstance(v, Mapping):
        raise SceneError(source, key, v, "must be a mapping")
    return v


def _unknown(source, prefix, data, allowed):
    for k in data:
        if k not in allowed:
            raise SceneError(
                source,
                f"{prefix}{k}",
                data[k],
                f"unknown key (known: {', '.join(sorted(allowed))})",
            )


def _params(source, cls, data, prefix, build=None):
    try:
        return build(data, prefix) if build else from_mapping(cls, data, prefix)
    except ParameterError as e:
        raise SceneError(source, e.key, e.value, e.reason) from None
    except TypeError as e:
        raise SceneError(source, prefix.rstrip("."), data, str(e)) from None


def scene_from_dict(data: Mapping[str, Any], source: str = "<dict>") -> Scene:
    """Validate a scene mapping and build a :class:`Scene`.

    Raises
    ------
    SceneError
        Naming ``source``, the dotted key and the offending value.
    """
    data = _mapping(source, "<top>", data)
    _unknown(source, "", data, _TOP_KEYS)
    kw: dict = {"source": source}
    if "name" in data:
        if not isinstance(data["name"], str) or not data["name"]:
            raise SceneError(source, "name", data["name"], "must be a non-empty string")
        kw["name"] = data["name"]
    kind = data.get("kind", "pinch")
    if kind not in ("pinch", "fingertip_press"):
        raise SceneError(source, "kind", kind, "must be pinch or fingertip_press")
    kw["kind"] = kind
    if "description" in data:
        kw["description"] = str(data["description"])
    gripper = _params(
        source, GripperParams, _mapping(source, "gripper", data.get("gripper")), "gripper."
    )
    kw["gripper"] = gripper
    kw["pid"] = _params(
        source,
        PidGains,
        _mapping(source, "pid", data.get("pid")),
        "pid.",
        build=lambda d, prefix: pid_gains_from_mapping(d, prefix, source),
    )
    effects = _params(source, Effects, _mapping(source, "effects", data.get("effects")), "effects.")
    kw["effects"] = effects

    lim = _pair(
        source, "joint_limits_deg", data.get("joint_limits_deg", list(DEFAULT_JOINT_LIMITS_DEG))
    )
    if not lim[0] < lim[1] or lim[0] < -90 or lim[1] > 90:
        raise SceneError(
            source, "joint_limits_deg", list(lim), "must be [lo, hi] with -90 <= lo < hi <= 90"
        )
    kw["joint_limits"] = tuple(math.radians(v) for v in lim)

    def in_limits(key, deg):
        if not lim[0] <= deg <= lim[1]:
            raise SceneError(
                source,
                key,
                deg,
                f"outside the joint limits [{lim[0]}, {lim[1]}] deg (joint_limits_deg)",
            )
        return math.radians(deg)

    init = data.get("initial_state")
    grasp = None
    if init == "grasp":
        init, grasp = {}, "first motion"
    init = _mapping(source, "initial_state", init)
    _unknown(
        source,
        "initial_state.",
        init,
        {"x", "y", "theta_deg", "theta1_deg", "theta2_deg", "grasp_deg"},
    )
    if "grasp_deg" in init:
        grasp = tuple(
            in_limits(f"initial_state.grasp_deg[{i}]", v)
            for i, v in enumerate(_pair(source, "initial_state.grasp_deg", init["grasp_deg"]))
        )
        if set(init) - {"grasp_deg"}:
            raise SceneError(
                source,
                "initial_state",
                dict(init),
                "grasp_deg starts from the equilibrium; it takes no pose or joint keys beside it",
            )
    # the contact state: what the file gives, else this geometry's undeformed contact
    try:
        th_c, y_c = undeformed_contact(gripper)
    except ValueError as exc:
        th_c, y_c = 0.0, gripper.L
        if kind == "pinch" and not {"theta1_deg", "theta2_deg"} <= set(init):
            raise SceneError(
                source, "gripper", dict(_mapping(source, "gripper", data.get("gripper"))), str(exc)
            ) from None
    joints = tuple(
        in_limits(
            f"initial_state.{k}",
            _num(source, f"initial_state.{k}", init.get(k, math.degrees(th_c))),
        )
        for k in ("theta1_deg", "theta2_deg")
    )
    if "y" in init:
        y0 = _num(source, "initial_state.y", init["y"])
    elif "theta1_deg" in init or "theta2_deg" in init:
        c1, c2 = fingertip_centres(gripper, joints[0], joints[1])[1::2]
        y0 = 0.5 * (float(c1) + float(c2))
    else:
        y0 = y_c
    pose = (
        _num(source, "initial_state.x", init.get("x", 0.0)),
        y0,
        math.radians(_num(source, "initial_state.theta_deg", init.get("theta_deg", 0.0))),
    )
    kw["initial_pose"], kw["initial_joints"] = pose, joints

    sched = _mapping(source, "schedule", data.get("schedule"))
    _unknown(source, "schedule.", sched, {"hold_s", "ramp_s", "motions_deg"})
    hold = _num(source, "schedule.hold_s", sched.get("hold_s", 1.0), positive=True)
    kw["ramp_s"] = _num(source, "schedule.ramp_s", sched.get("ramp_s", 0.3), nonneg=True)
    raw = (
        sched.get("motions_deg", [list(m) for m in TABLE2_DEG])
        if kind == "pinch"
        else sched.get("motions_deg", [[0, 0]])
    )
    if not isinstance(raw, (list, tuple)) or not raw:
        raise SceneError(source, "schedule.motions_deg", raw, "must be a non-empty list")
    motions = []
    for i, m in enumerate(raw):
        key = f"schedule.motions_deg[{i}]"
        dur, torque = hold, (0.0, 0.0)
        if isinstance(m, Mapping):
            _unknown(source, key + ".", m, {"theta_deg", "hold_s", "torque_Nm"})
            if "theta_deg" not in m:
                raise SceneError(source, key + ".theta_deg", None, "missing value")
            dur = _num(source, key + ".hold_s", m.get("hold_s", hold), positive=True)
            if "torque_Nm" in m:
                torque = _pair(source, key + ".torque_Nm", m["torque_Nm"])
            m = m["theta_deg"]
            key += ".theta_deg"
        deg = _pair(source, key, m)
        motions.append(
            Motion(tuple(in_limits(f"{key}[{j}]", deg[j]) for j in range(2)), dur, torque)
        )
    kw["motions"] = tuple(motions)
    if grasp == "first motion":
        grasp = motions[0].theta_d
    if grasp is not None and kind == "pinch":
        kw["initial_grasp"] = tuple(grasp)

    forces = data.get("external_force", [])
    if not isinstance(forces, (list, tuple)):
        raise SceneError(source, "external_force", forces, "must be a list of pulses")
    pulses = []
    for i, fp in enumerate(forces):
        key = f"external_force[{i}]"
        fp = _mapping(source, key, fp)
        _unknown(source, key + ".", fp, {"t_start_s", "t_end_s", "force_N", "point_m"})
        for req in ("t_start_s", "t_end_s", "force_N"):
            if req not in fp:
                raise SceneError(source, f"{key}.{req}", None, "missing value")
        t0 = _num(source, key + ".t_start_s", fp["t_start_s"], nonneg=True)
        t1 = _num(source, key + ".t_end_s", fp["t_end_s"])
        if not t1 > t0:
            raise SceneError(source, key + ".t_end_s", t1, f"must be after t_start_s = {t0}")
        pulses.append(
            ForcePulse(
                t0,
                t1,
                _pair(source, key + ".force_N", fp["force_N"]),
                _pair(source, key + ".point_m", fp.get("point_m", [0, 0])),
            )
        )
    if pulses and not effects.external_force:
        raise SceneError(
            source, "external_force", forces, "pulses are given but effects.external_force is false"
        )
    kw["forces"] = tuple(pulses)

    integ = _mapping(source, "integrator", data.get("integrator"))
    _unknown(source, "integrator.", integ, {"name", "rtol", "atol", "step_s"})
    name = integ.get("name", DEFAULT_INTEGRATOR)
    try:
        check_name(name)
    except ValueError as e:
        raise SceneError(source, "integrator.name", name, str(e)) from None
    kw["integrator"] = IntegratorSettings(
        name,
        *(
            None
            if integ.get(k) is None
            else _num(source, f"integrator.{k}", integ[k], positive=True)
            for k in ("rtol", "atol", "step_s")
        ),
    )

    out = _mapping(source, "output", data.get("output"))
    _unknown(source, "output.", out, {"sample_rate_hz"})
    kw["sample_rate_hz"] = _num(
        source, "output.sample_rate_hz", out.get("sample_rate_hz", 1000.0), positive=True
    )

    val = _mapping(source, "validity", data.get("validity"))
    _unknown(source, "validity.", val, {"tension", "on_grasp_loss", "mu", "floor_y_m"})
    kw["grasp_loss"] = _grasp_loss(source, val)
    ten = _mapping(source, "validity.tension", val.get("tension"))
    _unknown(source, "validity.tension.", ten, {"policy", "tolerance_N", "min_duration_s"})
    policy = ten.get("policy", TensionPolicy.policy)
    if policy not in TENSION_POLICIES:
        raise SceneError(
            source,
            "validity.tension.policy",
            policy,
            f"must be one of {', '.join(TENSION_POLICIES)}",
        )
    kw["tension"] = TensionPolicy(
        policy,
        _num(
            source,
            "validity.tension.tolerance_N",
            ten.get("tolerance_N", TensionPolicy.tolerance_N),
            positive=True,
        ),
        _num(
            source,
            "validity.tension.min_duration_s",
            ten.get("min_duration_s", TensionPolicy.min_duration_s),
            nonneg=True,
        ),
    )

    press = _mapping(source, "press", data.get("press"))
    _unknown(source, "press.", press, {"d_m", "theta_p_deg"})
    if kind == "fingertip_press":
        d = press.get("d_m", [0.002, 0.004, 0.006, 0.0075])
        th = press.get("theta_p_deg", list(range(-40, 41, 5)))
        for key, vals in (("press.d_m", d), ("press.theta_p_deg", th)):
            if not isinstance(vals, (list, tuple)) or not vals:
                raise SceneError(source, key, vals, "must be a non-empty list of numbers")
        kw["press_d"] = tuple(
            _num(source, f"press.d_m[{i}]", v, nonneg=True) for i, v in enumerate(d)
        )
        for i, v in enumerate(kw["press_d"]):
            if v >= gripper.a:
                raise SceneError(
                    source,
                    f"press.d_m[{i}]",
                    v,
                    f"must be below the fingertip radius a = {gripper.a} m",
                )
        kw["press_theta_p"] = tuple(
            math.radians(_num(source, f"press.theta_p_deg[{i}]", v)) for i, v in enumerate(th)
        )
        for i, v in enumerate(kw["press_theta_p"]):
            if abs(v) >= 0.5 * math.pi:
                raise SceneError(
                    source,
                    f"press.theta_p_deg[{i}]",
                    math.degrees(v),
                    "|theta_p| must be below 90 deg",
                )
    elif press:
        raise SceneError(source, "press", dict(press), "only for kind: fingertip_press")

    scene = Scene(**kw)
    if kind == "pinch":
        q = scene.contact_q()
        for i, tip in enumerate(("right", "left")):
            if q[DN1 + i] < -gripper.delta_c:
                raise SceneError(
                    source,
                    "initial_state",
                    dict(init),
                    f"the {tip} fingertip does not touch the object (dn = {q[DN1 + i]:.4e} m)",
                )
            if q[DN1 + i] >= gripper.a:
                raise SceneError(
                    source,
                    "initial_state",
                    dict(init),
                    f"the {tip} fingertip deformation {q[DN1 + i]:.4e} m reaches the radius a",
                )
        if scene.initial_grasp is not None:
            from .equilibrium import NoEquilibrium

            try:
                scene.initial_q()
            except NoEquilibrium as exc:
                deg = [round(math.degrees(v), 6) for v in scene.initial_grasp]
                raise SceneError(
                    source,
                    "initial_state",
                    data.get("initial_state"),
                    f"no stable grasp to start from at {deg} deg: {exc}",
                ) from None
    return scene
