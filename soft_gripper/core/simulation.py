"""Run a scene: integrate the pinch motion by motion, watch validity, summarise.

The inputs are piecewise constant between the scene's breakpoints (motion
starts, force on/off), so each piece is integrated by a fresh integrator:
adaptive methods never step across a jump.  A prescribed joint motion
(``finger_dynamics: false``) is the exception: a continuous function of time
within a piece (:mod:`~soft_gripper.core.joint_motion`), followed by every
integrator.  After every accepted step the
state is checked against docs/model.md §9; leaving validity stops the run with a
:class:`~soft_gripper.core.validity.Diagnosis` (time, quantity, fingertip,
value, limit) carried by :class:`SimulationError` together with the partial
result.  Samples are taken on a uniform grid from the integrator's dense
output.

One loop in :func:`simulate` for every integrator: each is a *segment
stepper* (:func:`make_stepper`) that integrates one piece of held input,
checks validity, samples its dense output and reports its counters
(:class:`SegmentOutcome`) — :class:`OdeSolverSegments` for the ``OdeSolver``
integrators, :class:`Rodas4Segments` for the compiled Rodas4 (one kernel call
per piece, the prescribed joint motion evaluated inside the kernel).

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

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from . import fingertip as ft
from .dynamics import Inputs, PinchSystem
from .integrators import DEFAULT_RTOL as INTEGRATORS_RTOL_DEFAULT
from .integrators import DEFAULT_STEP_S, INTEGRATORS, check_name, make_integrator
from .kinematics import (DN1, DN2, DT1, DT2, TH, TH1, TH2, X, Y, Geometry, constraint_values,
                         jacobian_rows)
from .scene import Scene
from .stability import STABILITY_FUNCTIONS, explicit_step_limit
from .validity import (Diagnosis, SimulationError, StepSizeRefused, check_state,
                       NonFiniteWatch, friction_ratio, integrator_failure, is_grasp_loss,
                       releasing_fingertip, tension_diagnosis, tension_event)
from . import release as rel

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
    #: (docs/model.md §9, :class:`~soft_gripper.core.validity.TensionPolicy`)
    tension: bool = False
    tension_duration_s: float = 0.0    # duration of the first such tension, s
    tension_fingertip: Optional[str] = None
    #: the object was released during or before this motion (``on_grasp_loss: release``):
    #: the contact quantities above cover the samples before the release only (NaN: none)
    released: bool = False
    #: ... and lay at rest on the floor at the motion's end
    dropped: bool = False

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
                "tension_fingertip": self.tension_fingertip,
                "released": self.released, "dropped": self.dropped} if not self.released \
            else _released_json(self)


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
    #: when, why and at which motion the object was released (``on_grasp_loss: release``)
    release: Optional[rel.ReleaseRecord] = None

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
                "diagnosis": None if self.diagnosis is None else self.diagnosis.to_json(),
                "release": None if self.release is None else self.release.to_json()}


def held_segments(scene: Scene, inputs: Inputs):
    """Yield ``(t0, t1, held)``: the pieces of constant input and their inputs.

    The pieces run between the scene's breakpoints (motion starts, force
    on/off); over each, the set-point, the torque and the external force are
    held.  ``held`` is a new :class:`Inputs` per piece (``inputs`` supplies
    what does not change, the prescribed joint motion); ``inputs`` itself is
    not modified.
    """
    starts = scene.motion_starts()
    bps = scene.breakpoints()
    for t0, t1 in zip(bps[:-1], bps[1:]):
        motion = scene.motions[int(np.searchsorted(starts, t0, side="right") - 1)]
        force, point = scene.force_at(t0)
        yield t0, t1, dataclasses.replace(
            inputs, theta_d=np.asarray(motion.theta_d, float),
            torque=np.asarray(motion.torque, float), force=force, force_point=point)


def build_system(scene: Scene, solver: str = "structured") -> PinchSystem:
    """The :class:`PinchSystem` of a scene (its effects, gains and κ)."""
    return PinchSystem(scene.gripper, scene.effects, scene.pid, scene.kappa(), solver=solver)


def simulate(scene: Scene, *, integrator: Optional[str] = None, rtol: Optional[float] = None,
             atol=None, step_s: Optional[float] = None, sample_rate_hz: Optional[float] = None,
             solver: str = "structured", jacobian: bool = False,
             on_grasp_loss: Optional[str] = None) -> SimulationResult:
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
    on_grasp_loss : {"stop", "release"}, optional
        Override the scene's ``validity.on_grasp_loss``: at a grasp loss
        (:func:`~soft_gripper.core.validity.is_grasp_loss`) stop with the
        diagnosis, or release the object (:mod:`~soft_gripper.core.release`) and
        go on (``result.release`` says when and why).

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
    if on_grasp_loss is not None:
        scene = dataclasses.replace(scene, grasp_loss=dataclasses.replace(
            scene.grasp_loss, on_grasp_loss=on_grasp_loss))
    name = integrator or scene.integrator.name
    check_name(name)
    rtol = rtol if rtol is not None else scene.integrator.rtol
    atol = atol if atol is not None else scene.integrator.atol
    step_s = step_s if step_s is not None else scene.integrator.step_s
    rate = sample_rate_hz or scene.sample_rate_hz
    system = build_system(scene, solver)
    base_inputs = Inputs(joint_motion=None if scene.effects.finger_dynamics
                         else scene.joint_schedule)
    y = system.state_from_full(scene.initial_q())
    blocks: list = []
    counters = {"nfev": 0, "njev": 0, "nlu": 0, "steps": 0}
    settings = dict(rtol=rtol, step_s=step_s)
    t_wall = time.perf_counter()

    released, record = None, None     # the run after a release (on_grasp_loss: release)

    def finish(diag=None):
        return _finish(scene, system, name, blocks, y, counters, t_wall, diag, settings, record)

    try:
        stepper = make_stepper(name, system, rtol=rtol, atol=atol, step_s=step_s,
                               jacobian=jacobian)
    except StepperRefused as e:
        raise SimulationError(e.diagnosis, finish(e.diagnosis)) from None
    # the one loop: every integrator behind the segment-stepper contract
    dt_sample = 1.0 / rate
    n_total = int(round(scene.duration_s * rate))
    next_k = 0                                 # index of the next sample time
    for t0, t1, inputs in held_segments(scene, base_inputs):
        first = None
        if next_k == 0:
            first = stepper.sample(np.array([t0]), y[None, :], inputs)
            next_k = 1
        k_end = min(n_total, int(math.floor((t1 + 1e-12) / dt_sample)))
        ts = np.arange(next_k, k_end + 1) * dt_sample
        if released is not None:                  # the fingers alone, the object free
            blocks.append(released.run(t1, inputs, ts, SAMPLE_COLUMNS))
            next_k += len(ts)
            continue
        out = stepper.run(t0, t1, y, inputs, ts)
        if first is not None and not out.refused:   # a refused run has no samples at all
            blocks.append(first)
        for key in counters:
            counters[key] += int(out.counters.get(key, 0))
        out = _sample_loss(scene, stepper, out, t0, y, inputs, ts, blocks, counters, dt_sample)
        blocks.append(out.samples)
        next_k += len(out.samples)
        y = out.y
        diag = out.diagnosis
        if diag is not None and scene.grasp_loss.on_grasp_loss == "release" \
                and is_grasp_loss(diag):
            released = rel.ReleasedRun(system, diag.time_s, *rel.release_state(
                system, diag.time_s, out.y if out.y_stop is None else out.y_stop, inputs),
                rel.floor_height(scene), rtol if rtol is not None else 1e-6)
            record = released.record(diag, rel.motion_at(scene, diag.time_s))
            rest = ts[len(out.samples):]
            blocks.append(released.run(t1, inputs, rest, SAMPLE_COLUMNS))
            next_k += len(rest)
        elif diag is not None:
            raise (StepSizeRefused if out.refused else SimulationError)(diag, finish(diag))
    return finish() if record is not None else _apply_tension_policy(finish())


def _sample_loss(scene, stepper, out, t0, y0, inputs, ts, blocks, counters, dt_sample):
    """``out``, or the piece run again up to a grasp loss its samples show.

    A friction demand beyond ``mu`` or (with ``on_grasp_loss: release``) a
    tension beyond a ``stop`` policy is seen on the samples
    (:func:`~soft_gripper.core.release.sample_loss`); the piece is integrated
    again from its start to that sample (the steps before it are the same),
    so that the outcome's state is the state there, and its diagnosis is the
    loss.
    """
    loss = rel.sample_loss(scene, SAMPLE_COLUMNS, out.samples, blocks, dt_sample)
    if loss is None or (out.diagnosis is not None and out.diagnosis.time_s < loss.time_s):
        return out
    again = stepper.run(t0, loss.time_s, y0, inputs, ts[ts <= loss.time_s + 1e-12])
    for key in counters:
        counters[key] += int(again.counters.get(key, 0))
    return dataclasses.replace(again, diagnosis=again.diagnosis or loss)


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


@dataclass
class SegmentOutcome:
    """What a segment stepper returns for one piece of constant input.

    Attributes
    ----------
    y : ndarray, shape (ny,)
        State at the end of the piece, or where the stepper stopped.
    samples : ndarray, shape (n, len(SAMPLE_COLUMNS))
        Rows at the first ``n`` requested sample times (dense output).
    counters : dict
        ``steps``, ``nfev``, ``njev``, ``nlu`` spent on the piece.
    diagnosis : Diagnosis or None
        Why the stepper stopped before the end (validity left, integrator
        failed, step refused); None when it reached the end.
    refused : bool
        The piece was refused before integrating it (an explicit step beyond
        the stability limit): :class:`StepSizeRefused`.
    """

    y: np.ndarray
    samples: np.ndarray
    counters: dict
    diagnosis: Optional[Diagnosis] = None
    refused: bool = False
    #: the state at the diagnosis where ``y`` is not it (the compiled Rodas4's failure
    #: returns the piece's start as ``y``): where a release starts from
    y_stop: Optional[np.ndarray] = None


class StepperRefused(Exception):
    """A stepper cannot run at all (missing numba, bad tolerances): its diagnosis."""

    def __init__(self, diagnosis: Diagnosis):
        super().__init__(diagnosis.message)
        self.diagnosis = diagnosis


def make_stepper(name: str, system: PinchSystem, *, rtol=None, atol=None, step_s=None,
                 jacobian: bool = False):
    """The segment stepper of integrator ``name`` for ``system``.

    The contract (both classes below): ``run(t0, t1, y, inputs, ts)``
    integrates one piece of held input from a fresh start, checks docs/model.md
    §9 after every accepted step, samples the dense output at the times
    ``ts`` and returns a :class:`SegmentOutcome`; ``sample(ts, Ys, inputs)``
    gives the sample rows of given states.

    Raises
    ------
    StepperRefused
        The stepper cannot run (its diagnosis says why).
    """
    if INTEGRATORS[name][1] == "compiled":
        return Rodas4Segments(system, rtol=rtol, atol=atol)
    return OdeSolverSegments(name, system, rtol=rtol, atol=atol, step_s=step_s,
                             jacobian=jacobian)


class OdeSolverSegments:
    """The ``OdeSolver`` integrators (rk4, rosenbrock_w2, scipy's) as a segment stepper.

    Explicit fixed-step methods are checked against their stability limit at
    the start of every piece (the piece is refused, not integrated).
    """

    def __init__(self, name, system, *, rtol=None, atol=None, step_s=None, jacobian=False):
        self.name, self.system = name, system
        self.rtol, self.atol, self.step_s = rtol, atol, step_s
        self.jacobian = jacobian and getattr(system, "jacobian", None) is not None

    def _row(self, t, yv, inputs):
        system = self.system
        ev = system.evaluate(t, yv, inputs)
        q, qd = ev.q, ev.qd
        T, U = system.kinetic(qd), system.potential(q)
        return (t, q[X], q[Y], q[TH], q[TH1], q[TH2], q[DN1], q[DN2], q[DT1], q[DT2],
                qd[X], qd[Y], qd[TH], qd[TH1], qd[TH2],
                inputs.theta_d[0], inputs.theta_d[1], ev.u[0], ev.u[1],
                *ev.lam, *ev.C, inputs.force[0], inputs.force[1], T, U)

    def sample(self, ts, Ys, inputs) -> np.ndarray:
        """Sample rows (n, len(SAMPLE_COLUMNS)) of states ``Ys`` at times ``ts``."""
        return _rows([self._row(float(t), yv, inputs) for t, yv in zip(ts, Ys)])

    def run(self, t0, t1, y, inputs, ts) -> SegmentOutcome:
        """Integrate [t0, t1] with ``inputs`` held; samples at ``ts``."""
        system, name = self.system, self.name
        p = system.params
        cnt = {"steps": 0, "nfev": 0, "njev": 0, "nlu": 0}
        rows: list = []
        solver_obj = None

        def outcome(yv, diag=None, refused=False):
            if solver_obj is not None:
                for key in ("nfev", "njev", "nlu"):
                    cnt[key] = getattr(solver_obj, key, 0)
            return SegmentOutcome(np.array(yv, float), _rows(rows), cnt, diag, refused)

        if name in STABILITY_FUNCTIONS:
            h = self.step_s if self.step_s is not None else DEFAULT_STEP_S[name]
            lim = explicit_step_limit(name, system.jacobian(t0, y, inputs))
            if h > lim.h_max_s:
                return outcome(y, Diagnosis(t0, "step_size", None, float(h), lim.h_max_s,
                                            f"{lim.explain(h)} (checked at the start of the "
                                            f"segment t = {t0:.6f} s)"), refused=True)
        fun = NonFiniteWatch(lambda t, yy: system.rhs(t, yy, inputs))
        jac = (lambda t, yy: system.jacobian(t, yy, inputs)) if self.jacobian else None  # noqa: E731
        try:
            solver_obj = make_integrator(name, fun, t0, y, t1, rtol=self.rtol, atol=self.atol,
                                         step_s=self.step_s, jac=jac)
        except ValueError as e:
            return outcome(y, Diagnosis(t0, "integrator", None, None, None, str(e)))
        k = 0
        tiny = 0
        while solver_obj.status == "running":
            failure = _step(solver_obj)
            cnt["steps"] += 1
            h = getattr(solver_obj, "step_size", None)
            tiny = tiny + 1 if h is not None and h < STEP_FLOOR_REL * max(
                1.0, abs(solver_obj.t)) else 0
            if failure is None and tiny >= STEP_FLOOR_STEPS:
                failure = (f"its step size stayed below {STEP_FLOOR_REL:g} s for "
                           f"{STEP_FLOOR_STEPS} steps in a row (stalled)")
            if failure is None and not np.all(np.isfinite(solver_obj.y)):
                failure = "the state went non-finite"
            if failure is not None:
                return outcome(y, integrator_failure(
                    name, solver_obj.t, failure, solver_obj.y, state_names(system), fun,
                    _releasing(system, solver_obj.t, y, inputs)))
            y = solver_obj.y
            q9, _, _ = system.full(solver_obj.t, y, inputs)
            diag = check_state(p, solver_obj.t, q9, y)
            if diag is not None:
                return outcome(y, diag)
            if k < len(ts) and ts[k] <= solver_obj.t + 1e-12:
                dense = solver_obj.dense_output()
                while k < len(ts) and ts[k] <= solver_obj.t + 1e-12:
                    tk = float(ts[k])
                    rows.append(self._row(tk, y if abs(tk - solver_obj.t) < 1e-12
                                          else dense(tk), inputs))
                    k += 1
        return outcome(y)


class Rodas4Segments:
    """The compiled adaptive Rodas4 (:mod:`~soft_gripper.core.fast`) as a segment stepper.

    One kernel call per piece: error-controlled steps with the analytic
    Jacobian, samples from the method's continuous extension, docs/model.md
    §9 checked after every accepted step (the kernel stops there;
    :func:`check_state` then writes the diagnosis), and the samples' extra
    columns computed vectorised (:func:`sample_block`).  The inputs are held
    over the piece except a prescribed joint motion (``finger_dynamics:
    false``), which the kernel evaluates at every stage time from the scene's
    minimum-jerk schedule (:func:`~soft_gripper.core.fast.ramp_vector`), with
    the ∂f/∂t term of a non-autonomous Rosenbrock method by the chain rule.
    The end of a ramp inside a piece (a jump of the jerk, so a kink of ∂f/∂t)
    is not a segment break: the error control takes it.
    """

    def __init__(self, system, *, rtol=None, atol=None):
        from . import fast

        def refuse(msg):
            raise StepperRefused(Diagnosis(0.0, "integrator", None, None, None, msg))

        if not fast.HAVE_NUMBA:
            refuse("rodas4 is compiled with numba, which is not installed")
        rtol = INTEGRATORS_RTOL_DEFAULT if rtol is None else float(rtol)
        atol = rtol * 1e-3 if atol is None else atol
        if not rtol > 0 or np.ndim(atol) != 0 or not float(atol) > 0:
            refuse(f"rodas4 needs rtol > 0 and a scalar atol > 0 "
                   f"(rtol = {rtol!r}, atol = {atol!r})")
        self.system, self.rtol, self.atol = system, rtol, float(atol)
        self.fp = fast.fast_for(system)
        self.kernel = getattr(fast.kernels(), f"rodas4s_{self.fp.variant}")
        self.V = np.array([system.params.delta_c, system.params.a])

    def sample(self, ts, Ys, inputs) -> np.ndarray:
        """Sample rows (n, len(SAMPLE_COLUMNS)) of states ``Ys`` at times ``ts``."""
        U, G = self.fp.vectors(float(ts[0]) if len(ts) else 0.0, inputs)
        return sample_block(self.system, self.fp, np.asarray(ts, float), np.asarray(Ys, float),
                            inputs, U, G)

    def run(self, t0, t1, y, inputs, ts) -> SegmentOutcome:
        """Integrate [t0, t1] with ``inputs`` held (a prescribed joint motion
        followed); samples at ``ts``."""
        from .fast import ramp_vector
        system, fp = self.system, self.fp
        U, G = fp.vectors(t0, inputs)
        ts = np.asarray(ts, float)
        empty = np.zeros((0, len(SAMPLE_COLUMNS)))
        try:
            Q = ramp_vector(system, t0, inputs)
        except ValueError as e:
            return SegmentOutcome(np.array(y, float), empty, {}, Diagnosis(
                float(t0), "integrator", None, None, None, str(e)))
        try:
            # a fresh start at every input jump, as the OdeSolver integrators
            y_new, t_end, Ys, nout, cnt, _, status = self.kernel(
                float(t0), float(t1), np.asarray(y, float), fp.P, U, G, Q, self.rtol,
                self.atol, RODAS4_H0_S, ts, RODAS4_MAX_STEPS, self.V)
        except (ZeroDivisionError, ValueError, FloatingPointError) as e:
            return SegmentOutcome(np.array(y, float), empty, {}, integrator_failure(
                "rodas4", float(t0), f"the segment from t = {t0:.6f} s raised "
                f"{type(e).__name__}", y, state_names(system)))
        counters = {"steps": int(cnt[0]), "nfev": int(cnt[2]), "njev": int(cnt[3]),
                    "nlu": int(cnt[4])}
        samples = (sample_block(system, fp, ts[:nout], Ys[:nout], inputs, U, G) if nout
                   else empty)
        diag = None
        if status == 3:
            q9, _, _ = system.full(t_end, y_new, inputs)
            diag = check_state(system.params, t_end, q9, y_new) or Diagnosis(
                t_end, "state", None, None, None, "rodas4 left the model's validity")
        elif status != 0:
            why = (f"more than {RODAS4_MAX_STEPS} steps in one segment" if status == 1
                   else "step size underflow or non-finite state")
            diag = integrator_failure("rodas4", t_end, why, y_new, state_names(system),
                                      releasing=_releasing(system, t_end, y_new, inputs))
            y_stop, y_new = np.array(y_new, float), y
            return SegmentOutcome(np.array(y_new, float), samples, counters, diag,
                                  y_stop=y_stop)
        return SegmentOutcome(np.array(y_new, float), samples, counters, diag)


def _rows(rows) -> np.ndarray:
    return np.array(rows, float).reshape(-1, len(SAMPLE_COLUMNS))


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

    The same quantities as :meth:`PinchSystem.evaluate` (inputs ``U``, ``G``
    held over the block, except a prescribed joint motion, evaluated at each
    sample time from ``inputs.joint_motion``): the multipliers from the
    equations of motion ``M q̈ − Φᵀλ = f`` with q̈ from the compiled
    right-hand side.
    """
    p, eff = system.params, system.effects
    N, nq = Ys.shape[0], system.nq
    cols = list(system.coords)
    q = np.zeros((N, 9))
    qd = np.zeros((N, 9))
    q[:, cols] = Ys[:, :nq]
    qd[:, cols] = Ys[:, nq:2 * nq]
    Urows = np.tile(np.asarray(U, float), (N, 1))
    if not eff.finger_dynamics:
        # prescribed joints: (θ1, θ2, θ̇1, θ̇2, θ̈1, θ̈2) at each sample time, U[6:12] of each row
        Urows[:, 6:12] = [inputs.joint_motion(float(t)) for t in ts]
        q[:, TH1], q[:, TH2] = Urows[:, 6], Urows[:, 7]
        qd[:, TH1], qd[:, TH2] = Urows[:, 8], Urows[:, 9]
    yy = q[:, Y]
    geo = Geometry(p, *(q[:, i] for i in (X, Y, TH, TH1, TH2)))
    c, s, thp1, thp2 = geo.c, geo.s, geo.thp1, geo.thp2
    dn1, dn2, dt1, dt2 = q[:, DN1], q[:, DN2], q[:, DT1], q[:, DT2]
    C = np.stack(constraint_values(p, geo, dn1, dn2, dt1, dt2, system.kappa), 1)
    E = p.E
    has_dt = eff.has_dt
    if eff.fingertip_model == "radial":
        g1 = (ft.radial_gradient_cs(dn1, E), 0.0 * dn1, 0.0 * dn1)
        g2 = (ft.radial_gradient_cs(dn2, E), 0.0 * dn2, 0.0 * dn2)
        Upot = ft.radial_energy_cs(dn1, E) + ft.radial_energy_cs(dn2, E)
    else:
        sig = eff.sigma if has_dt else 0.0
        cp1, tp1, cp2, tp2 = np.cos(thp1), np.tan(thp1), np.cos(thp2), np.tan(thp2)
        g1 = ft.parallel_gradient_cs(dn1, dt1, cp1, tp1, E, sig)
        g2 = ft.parallel_gradient_cs(dn2, dt2, cp2, tp2, E, sig)
        Upot = (ft.parallel_energy_cs(dn1, dt1, cp1, tp1, E, eff.sigma)
                + ft.parallel_energy_cs(dn2, dt2, cp2, tp2, E, eff.sigma))
    if eff.gravity:
        Upot = Upot + p.m * p.g * yy
    # torques: the PID law (M15, compiled from core/pid.py) or the motion's constant torque
    u = np.empty((N, 2))
    fp_kernels().pid_torques_batch(np.ascontiguousarray(Ys), nq, G, np.asarray(U, float), u)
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
        getattr(fp_kernels(), f"rhs_batch_{fp.variant}")(np.ascontiguousarray(Ys), fp.P, Urows,
                                                          G, ydot)
        # the rows of the massive coordinates (prescribed joints are no equations)
        mas = [X, Y, TH] + ([TH1, TH2] if eff.finger_dynamics else [])
        Mm = np.array([p.m, p.m, p.I_obj, p.I_f, p.I_f])[:len(mas)]
        qdd = np.zeros((N, 9))
        qdd[:, cols] = ydot[:, nq:2 * nq]
        # the massive columns of Phi's rows (kinematics.jacobian_rows)
        PH1, PH2, PN1, PN2 = (np.zeros((N, len(mas))) for _ in range(4))
        for P, row in zip((PH1, PH2, PN1, PN2), jacobian_rows(p, geo)):
            for j, v in row:
                if j in mas:
                    P[:, mas.index(j)] = v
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


def _finish(scene, system, name, rows, y, counters, t_wall, diag, settings, release=None):
    wall = time.perf_counter() - t_wall
    if rows and isinstance(rows[0], np.ndarray):
        S = np.vstack(rows)
    else:
        S = np.array(rows, float).reshape(-1, len(SAMPLE_COLUMNS))
    motions = summarise_motions(scene, S, release) if len(S) else []
    return SimulationResult(scene, system, name, S, np.array(y, float), motions, wall,
                            counters["nfev"], counters["njev"], counters["nlu"],
                            counters["steps"], diag, settings, release)


def summarise_motions(scene: Scene, S: np.ndarray, release=None) -> list:
    """Per-motion summaries from the sample table (motions cut short are included).

    With a ``release`` (:class:`~soft_gripper.core.release.ReleaseRecord`) the
    contact quantities cover the samples up to it; the pose is the object's.
    """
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
        after = rel.released_sample_mask(W, release)
        th = W[:, [col["theta1"], col["theta2"]]]
        far = np.any(np.abs(th - th[-1]) > SETTLE_TOL_RAD, axis=1)
        # settled at the first sample after the last one outside the band, if the band
        # then held for the dwell (a motion cut short by a stop has not settled)
        t_in = float(W[np.flatnonzero(far)[-1] + 1, 0]) if np.any(far) else float(W[0, 0])
        done = end[0] >= t1 - 1e-9 and end[0] - t_in >= SETTLE_DWELL_S - 1e-9
        settle = t_in - float(t0) if done else math.inf
        # the contact quantities: over the samples while the object is held
        Wc = W[~after] if not after.all() else np.full((1, W.shape[1]), np.nan)
        C = np.abs(Wc[:, [col["C1H"], col["C2H"], col["R1"], col["R2"]]])
        lamH = Wc[:, [col["lam1H"], col["lam2H"]]]
        lamN = Wc[:, [col["lam1N"], col["lam2N"]]]
        ratio = friction_ratio(lamH, lamN)
        thp = np.stack([Wc[:, col["theta1"]] - Wc[:, col["theta"]],
                        Wc[:, col["theta2"]] + Wc[:, col["theta"]]], 1)
        dn = np.clip(Wc[:, [col["dn1"], col["dn2"]]], 0, None)
        cap = np.abs(thp) + np.arccos(np.clip(1 - dn / a, -1, 1))
        ev = (tension_event(Wc[:, 0], lamH, scene.tension, dt_sample) if not after.all()
              else None)
        if after.all():
            ratio = np.full(2, np.nan)
        out.append(MotionSummary(
            k + 1, float(t0), float(end[0]), np.array(m.theta_d),
            end[[col["theta1"], col["theta2"]]], end[[col["x"], col["y"], col["theta"]]],
            end[[col["dn1"], col["dn2"]]], end[[col["dt1"], col["dt2"]]], settle,
            float(C.max()), float(C[:, :2].max()), float(C[:, 2:].max()),
            float(lamH.min()), float(ratio.max()), float(cap.max()),
            ev is not None, 0.0 if ev is None else ev.duration_s,
            None if ev is None else ev.fingertip,
            released=bool(after.any() or (release is not None and release.t_s <= t0)),
            dropped=bool(release is not None and end[0] >= release.landing_time_s - 1e-12)))
    return out


def _released_json(m: MotionSummary) -> dict:
    """The JSON entry of a motion with the object released: the fingers, the object's
    pose, ``dropped``; the contact quantities of the held part (null: none)."""
    def num(v):
        return None if v is None or not math.isfinite(v) else float(v)
    held = MotionSummary.to_json(dataclasses.replace(m, released=False))
    for key in ("dn_m", "dt_m"):
        held[key] = [None, None]
    for key in ("max_constraint_residual", "max_holonomic_residual_m", "max_rolling_drift_m",
                "min_normal_force_N", "max_friction_ratio", "max_cap_edge_angle_deg"):
        held[key] = num(held[key])
    held.update(released=True, dropped=m.dropped)
    return held
