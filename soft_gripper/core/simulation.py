"""Run a scene: integrate the pinch motion by motion, watch validity, summarise.

The inputs are piecewise constant between the scene's breakpoints (motion
starts, force on/off), so each piece is integrated by a fresh integrator:
adaptive methods never step across a jump.  After every accepted step the
state is checked against MODEL.md §9; leaving validity stops the run with a
:class:`~soft_gripper.core.validity.Diagnosis` (time, quantity, fingertip,
value, limit) carried by :class:`SimulationError` together with the partial
result.  Samples are taken on a uniform grid from the integrator's dense
output.

Explicit fixed-step methods (rk4) are checked against their linear stability
limit (:mod:`~soft_gripper.core.stability`) with ``system.jacobian`` at the
start of every constant-input segment; a step beyond it raises
:class:`~soft_gripper.core.validity.StepSizeRefused` (a ``SimulationError``
with diagnosis quantity ``"step_size"`` and the segment's start time, and a
``ValueError``: the CLI exits with 2, refused input) before that segment is
integrated.  Adaptive explicit methods (rk45, dop853) choose stable steps
themselves and are not checked.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from . import fingertip as ft
from .dynamics import Inputs, PinchSystem
from .integrators import DEFAULT_RTOL as INTEGRATORS_RTOL_DEFAULT
from .integrators import DEFAULT_STEP_S, INTEGRATORS, make_integrator
from .kinematics import DN1, DN2, DT1, DT2, TH, TH1, TH2, X, Y
from .scene import Scene
from .stability import STABILITY_FUNCTIONS, explicit_step_limit
from .validity import (Diagnosis, SimulationError, StepSizeRefused, check_state,
                       NonFiniteWatch, integrator_failure, releasing_fingertip,
                       tension_diagnosis, tension_event)

#: Joint angles count as settled once they stay within this band around their
#: value at the motion's end (issue #2: 0.01°) ...
SETTLE_TOL_RAD = math.radians(0.01)
#: ... for at least this long before the motion ends; a motion that has not stayed in
#: the band this long has not settled (settle time ``inf``).  Without the dwell the band
#: around the last sample always holds at the last sample, and every motion would
#: "settle" within its hold time.
SETTLE_DWELL_S = 0.2

#: Columns of :attr:`SimulationResult.samples` (SI).
SAMPLE_COLUMNS = ("t", "x", "y", "theta", "theta1", "theta2", "dn1", "dn2", "dt1", "dt2",
                  "xd", "yd", "thetad", "theta1d", "theta2d",
                  "theta1_ref", "theta2_ref", "u1", "u2",
                  "lam1H", "lam2H", "lam1N", "lam2N", "C1H", "C2H", "R1", "R2",
                  "Fx_ext", "Fy_ext", "T", "U")


@dataclass
class MotionSummary:
    """One motion's outcome, values at its end unless noted (SI)."""

    index: int
    t_start_s: float
    t_end_s: float
    desired: np.ndarray
    theta: np.ndarray
    pose: np.ndarray
    dn: np.ndarray
    dt: np.ndarray
    settle_time_s: float
    max_constraint_residual: float     # max |C1H|, |C2H|, |R1|, |R2| over the motion, m
    max_holonomic_residual: float
    max_rolling_drift: float
    min_normal_force: float            # smallest λH over the motion, N
    max_friction_ratio: float          # largest |λN|/λH over the motion
    max_cap_edge_angle: float          # rad
    #: a normal force below −tolerance for longer than the scene's tension policy allows
    #: (MODEL.md §9, :class:`~soft_gripper.core.validity.TensionPolicy`)
    tension: bool = False
    tension_duration_s: float = 0.0    # duration of the first such tension, s
    tension_fingertip: Optional[str] = None

    @property
    def settled(self) -> bool:
        return math.isfinite(self.settle_time_s)

    def to_json(self) -> dict:
        """The documented ``simulate --json`` motion entry."""
        return {"index": self.index, "t_end_s": self.t_end_s,
                "desired_deg": [math.degrees(v) for v in self.desired],
                "theta_deg": [math.degrees(v) for v in self.theta],
                "offset_deg": [math.degrees(a - b) for a, b in zip(self.theta, self.desired)],
                "x_m": float(self.pose[0]), "y_m": float(self.pose[1]),
                "theta_obj_rad": float(self.pose[2]),
                "dn_m": [float(v) for v in self.dn], "dt_m": [float(v) for v in self.dt],
                "settle_time_s": self.settle_time_s if self.settled else None,
                "max_constraint_residual": self.max_constraint_residual,
                "max_holonomic_residual_m": self.max_holonomic_residual,
                "max_rolling_drift_m": self.max_rolling_drift,
                "min_normal_force_N": self.min_normal_force,
                "max_friction_ratio": self.max_friction_ratio,
                "max_cap_edge_angle_deg": math.degrees(self.max_cap_edge_angle),
                "tension": self.tension, "tension_duration_s": self.tension_duration_s,
                "tension_fingertip": self.tension_fingertip}


@dataclass
class SimulationResult:
    """Samples and summaries of a run.

    Attributes
    ----------
    samples : ndarray, shape (n_samples, len(SAMPLE_COLUMNS))
    final_state : ndarray, shape (ny,)
    motions : list of MotionSummary
    """

    scene: Scene
    system: PinchSystem
    integrator: str
    samples: np.ndarray
    final_state: np.ndarray
    motions: list
    wall_time_s: float
    nfev: int
    njev: int
    nlu: int
    steps: int
    diagnosis: Optional[Diagnosis] = None
    settings: dict = field(default_factory=dict)

    def column(self, name: str) -> np.ndarray:
        return self.samples[:, SAMPLE_COLUMNS.index(name)]

    @property
    def sim_time_s(self) -> float:
        return float(self.samples[-1, 0]) if len(self.samples) else 0.0

    def to_json(self) -> dict:
        """The documented ``simulate --json`` schema."""
        return {"scene": self.scene.name, "integrator": self.integrator,
                "settings": self.settings, "wall_time_s": self.wall_time_s,
                "sim_time_s": self.sim_time_s,
                "nfev": self.nfev, "njev": self.njev, "nlu": self.nlu, "steps": self.steps,
                "state_size": self.system.ny,
                "coordinates": list(self.system.coordinate_names),
                "motions": [m.to_json() for m in self.motions],
                "diagnosis": None if self.diagnosis is None else self.diagnosis.to_json()}


def held_segments(scene: Scene, inputs: Inputs):
    """Yield the (t0, t1) pieces of constant input, setting ``inputs`` for each.

    The pieces run between the scene's breakpoints (motion starts, force on/off);
    over each, the set-point, the torque and the external force are held.
    """
    starts = scene.motion_starts()
    bps = scene.breakpoints()
    for t0, t1 in zip(bps[:-1], bps[1:]):
        motion = scene.motions[int(np.searchsorted(starts, t0, side="right") - 1)]
        inputs.theta_d = np.asarray(motion.theta_d, float)
        inputs.torque = np.asarray(motion.torque, float)
        inputs.force, inputs.force_point = scene.force_at(t0)
        yield t0, t1


def build_system(scene: Scene, solver: str = "structured") -> PinchSystem:
    """The :class:`PinchSystem` of a scene (its effects, gains and κ)."""
    return PinchSystem(scene.gripper, scene.effects, scene.pid, scene.kappa(), solver=solver)


def simulate(scene: Scene, *, integrator: Optional[str] = None, rtol: Optional[float] = None,
             atol=None, step_s: Optional[float] = None, sample_rate_hz: Optional[float] = None,
             solver: str = "structured", jacobian: bool = False) -> SimulationResult:
    """Integrate a pinch scene from its initial state through its schedule.

    Parameters
    ----------
    scene : Scene
    integrator, rtol, atol, step_s
        Override the scene's integrator settings.
    sample_rate_hz : float, optional
        Override the output sampling rate.
    solver : {"structured", "augmented"}
        How (M13) is solved (see :class:`PinchSystem`).
    jacobian : bool
        Pass the system's analytic Jacobian to the integrator where one exists.

    Returns
    -------
    SimulationResult

    Raises
    ------
    SimulationError
        The run left the model's validity or the integrator failed; its
        ``diagnosis`` says when and why, ``partial`` holds the samples so far.
    StepSizeRefused
        (a SimulationError and a ValueError) rk4's step is beyond the
        stability limit at the start of a segment: diagnosis quantity
        ``"step_size"``, value the step, limit the largest stable step.
    """
    if scene.kind != "pinch":
        raise ValueError(f"scene {scene.name!r} is of kind {scene.kind!r}: only 'pinch' "
                         f"scenes are integrated")
    name = integrator or scene.integrator.name
    if name not in INTEGRATORS:
        raise ValueError(f"integrator {name!r} is unknown (known: {', '.join(INTEGRATORS)})")
    rtol = rtol if rtol is not None else scene.integrator.rtol
    atol = atol if atol is not None else scene.integrator.atol
    step_s = step_s if step_s is not None else scene.integrator.step_s
    rate = sample_rate_hz or scene.sample_rate_hz
    system = build_system(scene, solver)
    p = scene.gripper
    inputs = Inputs()
    if not scene.effects.finger_dynamics:
        inputs.joint_motion = scene.joint_motion
    y = system.state_from_full(scene.initial_q())
    rows: list = []
    counters = {"nfev": 0, "njev": 0, "nlu": 0, "steps": 0}
    t_wall = time.perf_counter()
    dt_sample = 1.0 / rate
    n_total = int(round(scene.duration_s * rate))
    next_k = 0                                 # index of the next sample time
    sys_jac = getattr(system, "jacobian", None) if jacobian else None
    jac = None if sys_jac is None else (lambda t, yy: sys_jac(t, yy, inputs))  # noqa: E731

    def sample(t, yv):
        ev = system.evaluate(t, yv, inputs)
        q, qd = ev.q, ev.qd
        T, U = system.kinetic(qd), system.potential(q)
        rows.append((t, q[X], q[Y], q[TH], q[TH1], q[TH2], q[DN1], q[DN2], q[DT1], q[DT2],
                     qd[X], qd[Y], qd[TH], qd[TH1], qd[TH2],
                     inputs.theta_d[0], inputs.theta_d[1], ev.u[0], ev.u[1],
                     *ev.lam, *ev.C, inputs.force[0], inputs.force[1], T, U))

    def partial(diag):
        res = _finish(scene, system, name, rows, y, counters, t_wall, diag,
                      dict(rtol=rtol, step_s=step_s))
        return SimulationError(diag, res)

    if name == "rodas4":
        return _apply_tension_policy(
            _simulate_rodas4(scene, system, inputs, y, rate, rtol, atol, step_s, t_wall))

    for t0, t1 in held_segments(scene, inputs):
        fun = NonFiniteWatch(lambda t, yy: system.rhs(t, yy, inputs))
        if name in STABILITY_FUNCTIONS:
            h = step_s if step_s is not None else DEFAULT_STEP_S[name]
            lim = explicit_step_limit(name, system.jacobian(t0, y, inputs))
            if h > lim.h_max_s:
                diag = Diagnosis(t0, "step_size", None, float(h), lim.h_max_s,
                                 f"{lim.explain(h)} (checked at the start of the segment "
                                 f"t = {t0:.6f} s)")
                res = _finish(scene, system, name, rows, y, counters, t_wall, diag,
                              dict(rtol=rtol, step_s=step_s))
                raise StepSizeRefused(diag, res)
        try:
            solver_obj = make_integrator(name, fun, t0, y, t1, rtol=rtol, atol=atol,
                                         step_s=step_s, jac=jac)
        except ValueError as e:
            raise partial(Diagnosis(t0, "integrator", None, None, None, str(e))) from None
        if next_k == 0:
            sample(t0, y)
            next_k = 1
        tiny = 0
        while solver_obj.status == "running":
            failure = _step(solver_obj)
            counters["steps"] += 1
            h = getattr(solver_obj, "step_size", None)
            tiny = tiny + 1 if h is not None and h < STEP_FLOOR_REL * max(
                1.0, abs(solver_obj.t)) else 0
            if failure is None and tiny >= STEP_FLOOR_STEPS:
                failure = (f"its step size stayed below {STEP_FLOOR_REL:g} s for "
                           f"{STEP_FLOOR_STEPS} steps in a row (stalled)")
            if failure is None and not np.all(np.isfinite(solver_obj.y)):
                failure = "the state went non-finite"
            if failure is not None:
                raise partial(integrator_failure(
                    name, solver_obj.t, failure, solver_obj.y, state_names(system),
                    scene.effects.finger_dynamics, fun,
                    _releasing(system, solver_obj.t, y, inputs)))
            y = solver_obj.y
            q9, _, _ = system.full(solver_obj.t, y, inputs)
            diag = check_state(p, solver_obj.t, q9, y)
            if diag is not None:
                raise partial(diag)
            if next_k <= n_total and next_k * dt_sample <= solver_obj.t + 1e-12:
                dense = solver_obj.dense_output()
                while next_k <= n_total and next_k * dt_sample <= solver_obj.t + 1e-12:
                    ts = next_k * dt_sample
                    sample(ts, y if abs(ts - solver_obj.t) < 1e-12 else dense(ts))
                    next_k += 1
        for key in ("nfev", "njev", "nlu"):
            counters[key] += getattr(solver_obj, key, 0)
    return _apply_tension_policy(_finish(scene, system, name, rows, y, counters, t_wall, None,
                                         dict(rtol=rtol, step_s=step_s)))


#: An adaptive scipy method whose step stays below STEP_FLOOR_REL * max(1 s, |t|) for
#: STEP_FLOOR_STEPS accepted steps in a row has stalled: LSODA does not report failure
#: there (measured on release_under_gravity: 1e5 steps of 1e-14-1e-13 s, no progress in
#: 50 s of wall time), BDF reports its own underflow at 10 eps |t|.
STEP_FLOOR_REL = 1e-12
STEP_FLOOR_STEPS = 100

#: Initial step of the compiled Rodas4 in every constant-input segment (s).
RODAS4_H0_S = 1e-5
#: Step attempts per segment before the compiled Rodas4 gives up.
RODAS4_MAX_STEPS = 10 ** 6


def _simulate_rodas4(scene, system, inputs, y, rate, rtol, atol, step_s, t_wall):
    """:func:`simulate` with the compiled adaptive Rodas4 (:mod:`~soft_gripper.core.fast`).

    One kernel call per constant-input segment: error-controlled steps with
    the analytic Jacobian, samples at the scene's rate from the method's
    continuous extension, MODEL.md §9 checked after every accepted step (the
    kernel stops there; :func:`check_state` then writes the diagnosis), and
    the samples' extra columns computed vectorised (:func:`sample_block`).
    """
    from . import fast
    name = "rodas4"
    p = scene.gripper
    blocks: list = []
    counters = {"nfev": 0, "njev": 0, "nlu": 0, "steps": 0}
    settings = dict(rtol=rtol, step_s=step_s)

    def fail(diag):
        res = _finish(scene, system, name, blocks, y, counters, t_wall, diag, settings)
        return SimulationError(diag, res)

    if not fast.HAVE_NUMBA:
        raise fail(Diagnosis(0.0, "integrator", None, None, None,
                             "rodas4 is compiled with numba, which is not installed"))
    if not scene.effects.finger_dynamics:
        raise fail(Diagnosis(0.0, "integrator", None, None, None,
                             "rodas4 holds the inputs constant per segment and needs dynamic "
                             "fingers (finger_dynamics: true); use radau or bdf"))
    rtol = INTEGRATORS_RTOL_DEFAULT if rtol is None else float(rtol)
    atol = rtol * 1e-3 if atol is None else atol
    if not rtol > 0 or np.ndim(atol) != 0 or not float(atol) > 0:
        raise fail(Diagnosis(0.0, "integrator", None, None, None,
                             f"rodas4 needs rtol > 0 and a scalar atol > 0 "
                             f"(rtol = {rtol!r}, atol = {atol!r})"))
    fp = fast.fast_for(system)
    kern = getattr(fast.kernels(), f"rodas4s_{fp.variant}")
    V = np.array([p.delta_c, p.a])
    dt_sample = 1.0 / rate
    n_total = int(round(scene.duration_s * rate))
    next_k = 0
    for t0, t1 in held_segments(scene, inputs):
        U, G = fp.vectors(t0, inputs)
        if next_k == 0:
            blocks.append(sample_block(system, fp, np.array([t0]), y[None, :], inputs, U, G))
            next_k = 1
        k_end = min(n_total, int(math.floor((t1 + 1e-12) / dt_sample)))
        ts = np.arange(next_k, k_end + 1) * dt_sample
        try:
            # a fresh start at every input jump, as the OdeSolver integrators
            y_new, t_end, Ys, nout, cnt, _, status = kern(
                float(t0), float(t1), np.asarray(y, float), fp.P, U, G, rtol, float(atol),
                RODAS4_H0_S, ts, RODAS4_MAX_STEPS, V)
        except (ZeroDivisionError, ValueError, FloatingPointError) as e:
            raise fail(integrator_failure(
                name, float(t0), f"the segment from t = {t0:.6f} s raised "
                f"{type(e).__name__}", y, state_names(system))) from None
        counters["steps"] += int(cnt[0])
        counters["nfev"] += int(cnt[2])
        counters["njev"] += int(cnt[3])
        counters["nlu"] += int(cnt[4])
        if nout:
            blocks.append(sample_block(system, fp, ts[:nout], Ys[:nout], inputs, U, G))
        next_k += nout
        if status == 3:
            y = y_new
            q9, _, _ = system.full(t_end, y, inputs)
            diag = check_state(p, t_end, q9, y) or Diagnosis(
                t_end, "state", None, None, None, "rodas4 left the model's validity")
            raise fail(diag)
        if status != 0:
            why = (f"more than {RODAS4_MAX_STEPS} steps in one segment" if status == 1
                   else "step size underflow or non-finite state")
            raise fail(integrator_failure(name, t_end, why, y_new, state_names(system),
                                          releasing=_releasing(system, t_end, y_new, inputs)))
        y = y_new
    return _finish(scene, system, name, blocks, y, counters, t_wall, None, settings)


def _step(solver) -> Optional[str]:
    """One ``solver.step()``; why it failed (a short clause), or None.

    scipy's implicit methods factorise the Newton matrix with input checks: a
    trial state beyond the model's validity (where the closed forms give NaN)
    raises ``ValueError: array must not contain infs or NaNs`` from inside the
    step, and overflows warn.  Both are the integrator's failure, reported as a
    diagnosis by the caller, never as bad input or a library warning.
    """
    try:
        with np.errstate(all="ignore"):
            msg = solver.step()
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as e:
        solver.status = "failed"
        return f"its step raised {type(e).__name__}"
    if solver.status == "failed":
        if "step size" in str(msg).lower():
            return ("its step size fell below the spacing of floating-point numbers at this "
                    "time (it cannot resolve the solution here)")
        return str(msg).rstrip(".")
    return None


def _releasing(system, t, y, inputs) -> Optional[tuple]:
    """(fingertip, dn) of a contact about to open at a failure, or None (finite y only)."""
    if not np.all(np.isfinite(y)):
        return None
    q9, _, _ = system.full(t, y, inputs)
    tip = releasing_fingertip(system.params, q9)
    return None if tip is None else (tip, float(q9[DN1 if tip == "right" else DN2]))


def state_names(system) -> tuple:
    """Names of the integrated state's entries (coordinates, velocities, PID integrals)."""
    q = tuple(system.coordinate_names)
    return q + tuple(f"{n}_dot" for n in q) + tuple(f"z{i + 1}" for i in range(system.nz))


def _apply_tension_policy(result: "SimulationResult") -> "SimulationResult":
    """Stop a finished run at its first tension where the scene's policy is ``stop``.

    The motions are flagged by :func:`summarise_motions` under either policy; with
    ``stop`` the run ends (``SimulationError``, quantity ``"tension"``) at the sample
    where the tension outlasted ``min_duration_s``, with the samples up to it as the
    partial result (the integration is deterministic, so those are the samples a run
    stopped there would have).
    """
    policy = result.scene.tension
    if policy.policy != "stop" or not any(m.tension for m in result.motions):
        return result
    S = result.samples
    ev = tension_event(S[:, 0], S[:, [SAMPLE_COLUMNS.index("lam1H"),
                                      SAMPLE_COLUMNS.index("lam2H")]], policy,
                       _sample_interval(result.scene, S))
    diag = tension_diagnosis(ev, policy)
    keep = S[:, 0] <= ev.t_report_s + 1e-12
    result.samples = S[keep]
    result.motions = summarise_motions(result.scene, result.samples)
    result.diagnosis = diag
    raise SimulationError(diag, result)


def _sample_interval(scene, S) -> float:
    return float(np.median(np.diff(S[:, 0]))) if len(S) > 1 else 1.0 / scene.sample_rate_hz


def sample_block(system, fp, ts, Ys, inputs, U, G) -> np.ndarray:
    """Rows of :data:`SAMPLE_COLUMNS` for states ``Ys`` (N, ny) at times ``ts``, vectorised.

    The same quantities as :meth:`PinchSystem.evaluate` (dynamic fingers,
    inputs constant over the block): the multipliers from the equations of
    motion ``M q̈ − Φᵀλ = f`` with q̈ from the compiled right-hand side.
    """
    p, eff = system.params, system.effects
    N, nq = Ys.shape[0], system.nq
    cols = list(system.coords)
    q = np.zeros((N, 9))
    qd = np.zeros((N, 9))
    q[:, cols] = Ys[:, :nq]
    qd[:, cols] = Ys[:, nq:2 * nq]
    x, yy, th, th1, th2 = (q[:, i] for i in (X, Y, TH, TH1, TH2))
    L, dfi, W, a, w = p.L, p.d_fi, p.W_fi, p.a, 0.5 * p.W_obj
    c, s = np.cos(th), np.sin(th)
    c1, s1, c2, s2 = np.cos(th1), np.sin(th1), np.cos(th2), np.sin(th2)
    p1x, p1y = W - L * s1 - dfi * c1 - x, L * c1 - dfi * s1 - yy
    p2x, p2y = x - (-W + L * s2 + dfi * c2), yy - (L * c2 - dfi * s2)
    P1e, P1t = p1x * c + p1y * s, -p1x * s + p1y * c
    P2e, P2t = p2x * c + p2y * s, -p2x * s + p2y * c
    thp1, thp2 = th1 - th, th2 + th
    dn1, dn2, dt1, dt2 = q[:, DN1], q[:, DN2], q[:, DT1], q[:, DT2]
    C = np.stack([P1e - (a - dn1) - w, P2e - (a - dn2) - w,
                  -P1t + a * thp1 + dt1 - system.kappa[0],
                  P2t + a * thp2 + dt2 - system.kappa[1]], 1)
    E = p.E
    has_dt = eff.has_dt
    if eff.fingertip_model == "radial":
        g1 = (ft.radial_gradient_cs(dn1, E), 0.0 * dn1, 0.0 * dn1)
        g2 = (ft.radial_gradient_cs(dn2, E), 0.0 * dn2, 0.0 * dn2)
        Upot = ft.radial_energy_cs(dn1, E) + ft.radial_energy_cs(dn2, E)
    else:
        sig = system._sigma if has_dt else 0.0
        cp1, tp1, cp2, tp2 = np.cos(thp1), np.tan(thp1), np.cos(thp2), np.tan(thp2)
        g1 = ft.parallel_gradient_cs(dn1, dt1, cp1, tp1, E, sig)
        g2 = ft.parallel_gradient_cs(dn2, dt2, cp2, tp2, E, sig)
        Upot = (ft.parallel_energy_cs(dn1, dt1, cp1, tp1, E, system._sigma)
                + ft.parallel_energy_cs(dn2, dt2, cp2, tp2, E, system._sigma))
    if eff.gravity:
        Upot = Upot + p.m * p.g * yy
    # torques: PID (M15) or the motion's constant torque
    if G[0] != 0.0:
        z = Ys[:, 2 * nq:2 * nq + 2]
        uu = -G[1] * (q[:, [TH1, TH2]] - G[7:9]) - G[2] * qd[:, [TH1, TH2]] - G[3] * z
        u = np.clip(uu, -G[4], G[4])
    else:
        u = np.broadcast_to(np.asarray(U[:2], float), (N, 2))
    f = np.zeros((N, 9))
    f[:, TH] = g1[2] - g2[2]
    f[:, TH1] = -g1[2] + u[:, 0]
    f[:, TH2] = -g2[2] + u[:, 1]
    f[:, DN1], f[:, DN2] = -g1[0], -g2[0]
    f[:, DT1], f[:, DT2] = -g1[1], -g2[1]
    if eff.gravity:
        f[:, Y] = -p.m * p.g
    if eff.viscosity:
        f[:, DN1] -= p.c_n * qd[:, DN1]
        f[:, DN2] -= p.c_n * qd[:, DN2]
        if has_dt:
            f[:, DT1] -= p.c_t * qd[:, DT1]
            f[:, DT2] -= p.c_t * qd[:, DT2]
    if eff.external_force:
        fx, fy = float(inputs.force[0]), float(inputs.force[1])
        rx, ry = float(inputs.force_point[0]), float(inputs.force_point[1])
        f[:, X] += fx
        f[:, Y] += fy
        f[:, TH] += (c * rx - s * ry) * fy - (s * rx + c * ry) * fx
    lam = np.empty((N, 4))
    lam[:, 0], lam[:, 1] = -f[:, DN1], -f[:, DN2]
    if has_dt:
        lam[:, 2], lam[:, 3] = -f[:, DT1], -f[:, DT2]
    else:
        # massive rows: Φ_Nᵀ λ_N = M q̈ − f − Φ_Hᵀ λ_H (consistent; normal equations)
        ydot = np.empty_like(Ys)
        getattr(fp_kernels(), f"rhs_batch_{fp.variant}")(np.ascontiguousarray(Ys), fp.P, U, G,
                                                          ydot)
        Mm = np.array([p.m, p.m, p.I_obj, p.I_f, p.I_f])
        mas = [X, Y, TH, TH1, TH2]
        qdd = np.zeros((N, 9))
        qdd[:, cols] = ydot[:, nq:2 * nq]
        dO1e = (-L * c1 + dfi * s1) * c + (-L * s1 - dfi * c1) * s
        dO1t = -(-L * c1 + dfi * s1) * s + (-L * s1 - dfi * c1) * c
        dO2e = (L * c2 - dfi * s2) * c + (-L * s2 - dfi * c2) * s
        dO2t = -(L * c2 - dfi * s2) * s + (-L * s2 - dfi * c2) * c
        zero = np.zeros(N)
        PH1 = np.stack([-c, -s, P1t, dO1e, zero], 1)
        PH2 = np.stack([c, s, P2t, zero, -dO2e], 1)
        PN1 = np.stack([-s, c, P1e - a, a - dO1t, zero], 1)
        PN2 = np.stack([-s, c, a - P2e, zero, a - dO2t], 1)
        r = (Mm * qdd[:, mas] - f[:, mas] - PH1 * lam[:, :1] - PH2 * lam[:, 1:2])
        A11 = np.einsum("ij,ij->i", PN1, PN1)
        A12 = np.einsum("ij,ij->i", PN1, PN2)
        A22 = np.einsum("ij,ij->i", PN2, PN2)
        b1 = np.einsum("ij,ij->i", PN1, r)
        b2 = np.einsum("ij,ij->i", PN2, r)
        det = A11 * A22 - A12 * A12
        lam[:, 2] = (A22 * b1 - A12 * b2) / det
        lam[:, 3] = (A11 * b2 - A12 * b1) / det
    T = 0.5 * (p.m * (qd[:, X] ** 2 + qd[:, Y] ** 2) + p.I_obj * qd[:, TH] ** 2
               + p.I_f * (qd[:, TH1] ** 2 + qd[:, TH2] ** 2))
    out = np.empty((N, len(SAMPLE_COLUMNS)))
    out[:, 0] = ts
    out[:, 1:10] = q
    out[:, 10:15] = qd[:, :5]
    out[:, 15] = inputs.theta_d[0]
    out[:, 16] = inputs.theta_d[1]
    out[:, 17:19] = u
    out[:, 19:23] = lam
    out[:, 23:27] = C
    out[:, 27] = inputs.force[0]
    out[:, 28] = inputs.force[1]
    out[:, 29] = T
    out[:, 30] = Upot
    return out


def fp_kernels():
    from . import fast
    return fast.kernels()


def _finish(scene, system, name, rows, y, counters, t_wall, diag, settings):
    wall = time.perf_counter() - t_wall
    if rows and isinstance(rows[0], np.ndarray):
        S = np.vstack(rows)
    else:
        S = np.array(rows, float).reshape(-1, len(SAMPLE_COLUMNS))
    motions = summarise_motions(scene, S) if len(S) else []
    return SimulationResult(scene, system, name, S, np.array(y, float), motions, wall,
                            counters["nfev"], counters["njev"], counters["nlu"],
                            counters["steps"], diag, settings)


def summarise_motions(scene: Scene, S: np.ndarray) -> list:
    """Per-motion summaries from the sample table (motions cut short are included)."""
    col = {n: i for i, n in enumerate(SAMPLE_COLUMNS)}
    out = []
    starts = scene.motion_starts()
    a = scene.gripper.a
    dt_sample = _sample_interval(scene, S)
    for k, m in enumerate(scene.motions):
        t0, t1 = starts[k], starts[k] + m.duration_s
        sel = (S[:, 0] >= t0 - 1e-12) & (S[:, 0] <= t1 + 1e-12)
        if not np.any(sel):
            break
        W = S[sel]
        end = W[-1]
        th = W[:, [col["theta1"], col["theta2"]]]
        far = np.any(np.abs(th - th[-1]) > SETTLE_TOL_RAD, axis=1)
        # settled at the first sample after the last one outside the band, if the band
        # then held for the dwell (a motion cut short by a stop has not settled)
        t_in = float(W[np.flatnonzero(far)[-1] + 1, 0]) if np.any(far) else float(W[0, 0])
        done = end[0] >= t1 - 1e-9 and end[0] - t_in >= SETTLE_DWELL_S - 1e-9
        settle = t_in - float(t0) if done else math.inf
        C = np.abs(W[:, [col["C1H"], col["C2H"], col["R1"], col["R2"]]])
        lamH = W[:, [col["lam1H"], col["lam2H"]]]
        lamN = W[:, [col["lam1N"], col["lam2N"]]]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(lamH > 0, np.abs(lamN) / lamH, np.inf)
        thp = np.stack([W[:, col["theta1"]] - W[:, col["theta"]],
                        W[:, col["theta2"]] + W[:, col["theta"]]], 1)
        dn = np.clip(W[:, [col["dn1"], col["dn2"]]], 0, None)
        cap = np.abs(thp) + np.arccos(np.clip(1 - dn / a, -1, 1))
        ev = tension_event(W[:, 0], lamH, scene.tension, dt_sample)
        out.append(MotionSummary(
            k + 1, float(t0), float(end[0]), np.array(m.theta_d),
            end[[col["theta1"], col["theta2"]]], end[[col["x"], col["y"], col["theta"]]],
            end[[col["dn1"], col["dn2"]]], end[[col["dt1"], col["dt2"]]], settle,
            float(C.max()), float(C[:, :2].max()), float(C[:, 2:].max()),
            float(lamH.min()), float(ratio.max()), float(cap.max()),
            ev is not None, 0.0 if ev is None else ev.duration_s,
            None if ev is None else ev.fingertip))
    return out
