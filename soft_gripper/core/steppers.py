"""Segment steppers: how one piece of held input is integrated, checked and sampled.

:func:`~soft_gripper.core.simulation.simulate` has one loop for every
integrator; what differs between integrators is behind the
:class:`SegmentStepper` protocol: ``run`` integrates one piece of constant
input from a fresh start, checks docs/model.md §9 after every accepted step,
samples the dense output and reports its counters (:class:`SegmentOutcome`);
``sample`` gives the sample rows of given states.  Two implementations:

* :class:`OdeSolverSegments` drives any ``OdeSolver`` integrator (rk4,
  rosenbrock_w2, scipy's) step by step, on the compiled right-hand side and
  Jacobian (:meth:`~soft_gripper.core.fast.FastPinch.held_functions`) where the
  kernels load, and turns the dense output at the sample times into rows once
  per piece (:func:`sample_block`);
* :class:`Rodas4Segments` runs the compiled Rodas4 as one kernel call per
  piece (the prescribed joint motion evaluated inside the kernel) and samples
  vectorised (:func:`sample_block`).

Explicit fixed-step methods (rk4) are checked against their linear stability
limit (:mod:`~soft_gripper.core.stability`) with ``system.jacobian`` at the
start of every constant-input segment; a step beyond it refuses the piece
(``SegmentOutcome.refused``) before it is integrated.  Adaptive explicit
methods (rk45, dop853) choose stable steps themselves and are not checked.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Protocol, runtime_checkable

import numpy as np

from .dynamics import BatchEvaluation, Inputs, PinchSystem
from .integrators import Settings
from .kinematics import DN1, DN2
from .results import empty_rows, sample_rows
from .stability import explicit_step_limit
from .validity import (
    Diagnosis,
    NonFiniteWatch,
    check_state,
    integrator_failure,
    releasing_fingertip,
)

#: An adaptive scipy method whose step stays below STEP_FLOOR_REL * max(1 s, |t|) for
#: STEP_FLOOR_STEPS accepted steps in a row has stalled: LSODA does not report failure
#: there (measured on release_under_gravity: 1e5 steps of 1e-14-1e-13 s, no progress in
#: 50 s of wall time), BDF reports its own underflow at 10 eps |t|.
STEP_FLOOR_REL = 1e-12
STEP_FLOOR_STEPS = 100

#: Initial step of the compiled Rodas4 in every constant-input segment (s).
RODAS4_H0_S = 1e-5
#: Step attempts per segment before the compiled Rodas4 gives up.
RODAS4_MAX_STEPS = 10**6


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
        the stability limit): :class:`~soft_gripper.core.validity.StepSizeRefused`.
    """

    y: np.ndarray
    samples: np.ndarray
    counters: dict
    diagnosis: Optional[Diagnosis] = None
    refused: bool = False
    #: the state at the diagnosis where ``y`` is not it (the compiled Rodas4's failure
    #: returns the piece's start as ``y``): where a release starts from
    y_stop: Optional[np.ndarray] = None


@runtime_checkable
class SegmentStepper(Protocol):
    """The contract between the loop of :func:`~soft_gripper.core.simulation.simulate` and
    an integrator."""

    def run(
        self, t0: float, t1: float, y: np.ndarray, inputs: Inputs, ts: np.ndarray
    ) -> SegmentOutcome:
        """Integrate [t0, t1] with ``inputs`` held, from a fresh start at ``y`` (ny,).

        Checks docs/model.md §9 after every accepted step and samples the
        dense output at the times ``ts`` (n,) inside the piece; a stop (validity
        left, integrator failed, piece refused) is the outcome's diagnosis,
        never an exception.
        """
        ...

    def sample(self, ts: np.ndarray, Ys: np.ndarray, inputs: Inputs) -> np.ndarray:
        """Sample rows (n, len(SAMPLE_COLUMNS)) of states ``Ys`` (n, ny) at times ``ts`` (n,)."""
        ...


class StepperRefused(Exception):
    """A stepper cannot run at all (missing numba, bad tolerances): its diagnosis."""

    def __init__(self, diagnosis: Diagnosis):
        super().__init__(diagnosis.message)
        self.diagnosis = diagnosis


def make_stepper(settings: Settings, system: PinchSystem) -> SegmentStepper:
    """The segment stepper of the resolved integrator ``settings`` for ``system``.

    The record decides: a compiled method runs as :class:`Rodas4Segments`
    (one kernel call per piece), every other one as :class:`OdeSolverSegments`.

    Raises
    ------
    StepperRefused
        The stepper cannot run (its diagnosis says why).
    """
    if settings.record.compiled:
        return Rodas4Segments(settings, system)
    return OdeSolverSegments(settings, system)


def _stack(evs, ts) -> BatchEvaluation:
    """One :class:`BatchEvaluation` of per-state :class:`Evaluation` s with their energies."""
    if not evs:
        z = np.zeros((0, 9))
        return BatchEvaluation(
            z, z, np.zeros((0, 2)), np.zeros((0, 4)), np.zeros((0, 4)), np.zeros(0), np.zeros(0)
        )
    ev, T, U = zip(*evs)
    return BatchEvaluation(
        np.array([e.q for e in ev], float),
        np.array([e.qd for e in ev], float),
        np.array([e.u for e in ev], float),
        np.array([e.lam for e in ev]),
        np.array([e.C for e in ev]),
        np.array(T, float),
        np.array(U, float),
    )


class OdeSolverSegments:
    """The ``OdeSolver`` integrators (rk4, rosenbrock_w2, scipy's) as a segment stepper.

    Explicit fixed-step methods are checked against their stability limit at
    the start of every piece (the piece is refused, not integrated).
    """

    def __init__(self, settings: Settings, system: PinchSystem):
        self.settings, self.system = settings, system
        self.name = settings.name
        self.solver_class = settings.solver_class
        #: the compiled kernels (:class:`~soft_gripper.core.fast.FastPinch`) behind the
        #: right-hand side, the Jacobian and the samples, or None: the reference Python
        #: (:meth:`PinchSystem.rhs`, :meth:`PinchSystem.evaluate`), ~20x slower an evaluation
        self.fp = compiled_pinch(system)
        #: (class, kernel) of the method's compiled step
        #: (:attr:`~soft_gripper.core.integrators.IntegratorRecord.compiled_step`), used
        #: with the analytic Jacobian where the kernels load, or None: :attr:`solver_class`
        self.compiled_step = None
        if settings.compiled_class is not None and self.fp is not None:
            kernel = settings.record.compiled_step[1].format(variant=self.fp.variant)
            try:
                self.compiled_step = (settings.compiled_class, getattr(self.fp._k, kernel))
            except (RuntimeError, AttributeError):
                pass  # the kernel does not load: scipy's method

    def _evaluation(self, t, yv, inputs):
        ev = self.system.evaluate(t, yv, inputs)
        return ev, self.system.kinetic(ev.qd), self.system.potential(ev.q)

    def sample(self, ts, Ys, inputs) -> np.ndarray:
        """Sample rows (n, len(SAMPLE_COLUMNS)) of states ``Ys`` at times ``ts``."""
        ts = np.asarray(ts, float)
        if self.fp is not None and len(ts):
            U, G = self.fp.vectors(float(ts[0]), inputs)
            return sample_block(self.system, self.fp, ts, np.asarray(Ys, float), inputs, U, G)
        evs = [self._evaluation(float(t), yv, inputs) for t, yv in zip(ts, Ys)]
        return sample_rows(ts, _stack(evs, ts), inputs)

    def run(self, t0, t1, y, inputs, ts) -> SegmentOutcome:
        """Integrate [t0, t1] with ``inputs`` held; samples at ``ts``."""
        system, name = self.system, self.name
        p = system.params
        cnt = {"steps": 0, "nfev": 0, "njev": 0, "nlu": 0}
        # the sampled states, turned into rows once at the end of the piece (one
        # vectorised evaluation, :func:`sample_block`, where the kernels are loaded)
        y_rows: list = []
        t_rows: list = []
        solver_obj = None

        def outcome(yv, diag=None, refused=False):
            if solver_obj is not None:
                for key in ("nfev", "njev", "nlu"):
                    cnt[key] = getattr(solver_obj, key, 0)
            rows = (
                self.sample(np.array(t_rows, float), np.array(y_rows, float), inputs)
                if t_rows
                else empty_rows()
            )
            return SegmentOutcome(np.array(yv, float), rows, cnt, diag, refused)

        settings = self.settings
        if settings.record.stability is not None:
            h = settings.step_s
            lim = explicit_step_limit(settings.record.stability, system.jacobian(t0, y, inputs))
            if h > lim.h_max_s:
                return outcome(
                    y,
                    Diagnosis(
                        t0,
                        "step_size",
                        None,
                        float(h),
                        lim.h_max_s,
                        f"{lim.explain(h)} (checked at the start of the segment t = {t0:.6f} s)",
                    ),
                    refused=True,
                )
        if self.fp is not None:
            rhs, analytic = self.fp.held_functions(t0, inputs)
        else:
            rhs = lambda t, yy: system.rhs(t, yy, inputs)  # noqa: E731
            analytic = lambda t, yy: system.jacobian(t, yy, inputs)  # noqa: E731
        fun = NonFiniteWatch(rhs)
        kw = dict(settings.options)
        if settings.analytic_jacobian:
            kw["jac"] = analytic
        cls = self.solver_class
        if self.compiled_step is not None:
            from .fast import ramp_vector

            try:
                Q = ramp_vector(system, t0, inputs)
            except ValueError:
                Q = None  # a joint motion the kernel cannot evaluate: scipy's method
            if Q is not None and t1 > t0:
                U, G = self.fp.vectors(t0, inputs)
                cls = self.compiled_step[0]
                kw.update(kernel=self.compiled_step[1], pinch=(self.fp.P, U, G, Q))
        try:
            solver_obj = cls(fun, t0, y, t1, **kw)
        except ValueError as e:
            return outcome(y, Diagnosis(t0, "integrator", None, None, None, str(e)))
        k = 0
        tiny = 0
        while solver_obj.status == "running":
            failure = _step(solver_obj)
            cnt["steps"] += 1
            h = getattr(solver_obj, "step_size", None)
            tiny = (
                tiny + 1
                if h is not None and h < STEP_FLOOR_REL * max(1.0, abs(solver_obj.t))
                else 0
            )
            if failure is None and tiny >= STEP_FLOOR_STEPS:
                failure = (
                    f"its step size stayed below {STEP_FLOOR_REL:g} s for "
                    f"{STEP_FLOOR_STEPS} steps in a row (stalled)"
                )
            if failure is None and not np.all(np.isfinite(solver_obj.y)):
                failure = "the state went non-finite"
            if failure is not None:
                return outcome(
                    y,
                    integrator_failure(
                        name,
                        solver_obj.t,
                        failure,
                        solver_obj.y,
                        state_names(system),
                        fun,
                        _releasing(system, solver_obj.t, y, inputs),
                    ),
                )
            y = solver_obj.y
            q9, _, _ = system.full(solver_obj.t, y, inputs)
            diag = check_state(p, solver_obj.t, q9, y)
            if diag is not None:
                return outcome(y, diag)
            if k < len(ts) and ts[k] <= solver_obj.t + 1e-12:
                # every sample time in this step at once: one call of the dense output
                k1 = int(np.searchsorted(ts, solver_obj.t + 1e-12, side="right"))
                tk = ts[k:k1]
                at_end = np.abs(tk - solver_obj.t) < 1e-12
                Yk = np.empty((len(tk), len(y)))
                if not at_end.all():
                    Yk[:] = solver_obj.dense_output()(tk).T
                Yk[at_end] = y
                t_rows.extend(tk)
                y_rows.extend(Yk)
                k = k1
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

    def __init__(self, settings: Settings, system: PinchSystem):
        from . import fast

        if not fast.HAVE_NUMBA:
            raise StepperRefused(
                Diagnosis(
                    0.0,
                    "integrator",
                    None,
                    None,
                    None,
                    f"{settings.name} is compiled with numba, which is not installed",
                )
            )
        # the tolerances were checked once, when the settings were resolved
        self.system, self.rtol, self.atol = system, settings.rtol, float(settings.atol)
        self.fp = fast.fast_for(system)
        self.kernel = getattr(fast.kernels(), f"rodas4s_{self.fp.variant}")
        self.V = np.array([system.params.delta_c, system.params.a])

    def sample(self, ts, Ys, inputs) -> np.ndarray:
        """Sample rows (n, len(SAMPLE_COLUMNS)) of states ``Ys`` at times ``ts``."""
        U, G = self.fp.vectors(float(ts[0]) if len(ts) else 0.0, inputs)
        return sample_block(
            self.system, self.fp, np.asarray(ts, float), np.asarray(Ys, float), inputs, U, G
        )

    def run(self, t0, t1, y, inputs, ts) -> SegmentOutcome:
        """Integrate [t0, t1] with ``inputs`` held (a prescribed joint motion
        followed); samples at ``ts``."""
        from .fast import ramp_vector

        system, fp = self.system, self.fp
        U, G = fp.vectors(t0, inputs)
        ts = np.asarray(ts, float)
        empty = empty_rows()
        try:
            Q = ramp_vector(system, t0, inputs)
        except ValueError as e:
            return SegmentOutcome(
                np.array(y, float),
                empty,
                {},
                Diagnosis(float(t0), "integrator", None, None, None, str(e)),
            )
        try:
            # a fresh start at every input jump, as the OdeSolver integrators
            y_new, t_end, Ys, nout, cnt, _, status = self.kernel(
                float(t0),
                float(t1),
                np.asarray(y, float),
                fp.P,
                U,
                G,
                Q,
                self.rtol,
                self.atol,
                RODAS4_H0_S,
                ts,
                RODAS4_MAX_STEPS,
                self.V,
            )
        except (ZeroDivisionError, ValueError, FloatingPointError) as e:
            return SegmentOutcome(
                np.array(y, float),
                empty,
                {},
                integrator_failure(
                    "rodas4",
                    float(t0),
                    f"the segment from t = {t0:.6f} s raised {type(e).__name__}",
                    y,
                    state_names(system),
                ),
            )
        counters = {
            "steps": int(cnt[0]),
            "nfev": int(cnt[2]),
            "njev": int(cnt[3]),
            "nlu": int(cnt[4]),
        }
        samples = sample_block(system, fp, ts[:nout], Ys[:nout], inputs, U, G) if nout else empty
        diag = None
        if status == 3:
            q9, _, _ = system.full(t_end, y_new, inputs)
            diag = check_state(system.params, t_end, q9, y_new) or Diagnosis(
                t_end, "state", None, None, None, "rodas4 left the model's validity"
            )
        elif status != 0:
            why = (
                f"more than {RODAS4_MAX_STEPS} steps in one segment"
                if status == 1
                else "step size underflow or non-finite state"
            )
            diag = integrator_failure(
                "rodas4",
                t_end,
                why,
                y_new,
                state_names(system),
                releasing=_releasing(system, t_end, y_new, inputs),
            )
            return SegmentOutcome(
                np.array(y, float), samples, counters, diag, y_stop=np.array(y_new, float)
            )
        return SegmentOutcome(np.array(y_new, float), samples, counters, diag)


def compiled_pinch(system: PinchSystem):
    """The compiled kernels of ``system`` an ``OdeSolver`` stepper needs, or None.

    A :class:`~soft_gripper.core.fast.FastPinch` whose right-hand side, Jacobian
    and sampling kernels all load (ahead of time, or numba's JIT); None without
    numba and without those kernels in the ahead-of-time module: the stepper
    then runs the reference Python.
    """
    from . import fast

    try:
        fp = fast.fast_for(system)
        if fp is None:
            return None
        # resolved now, not mid-run: a missing kernel means the reference path
        names = [f"rhs_{fp.variant}", f"jac_{fp.variant}", "pid_torques_batch"]
        if not system.effects.has_dt:
            names.append(f"rhs_batch_{fp.variant}")
        k = fast.kernels()
        for name in names:
            getattr(k, name)
    except (RuntimeError, AttributeError, ImportError):
        return None
    return fp


def sample_block(system, fp, ts, Ys, inputs, U, G) -> np.ndarray:
    """Rows of :data:`~soft_gripper.core.results.SAMPLE_COLUMNS` for states ``Ys`` (N, ny)
    at times ``ts`` (N,), vectorised.

    :meth:`PinchSystem.evaluate_batch` (the forces and multipliers of
    :meth:`PinchSystem.evaluate`) with the torques from the compiled PID law
    and, without d_t, the accelerations from the compiled right-hand side
    (inputs ``U``, ``G`` held over the block, except a prescribed joint motion,
    evaluated at each sample time from ``inputs.joint_motion``).
    """
    from . import fast

    k = fast.kernels()
    Ys = np.ascontiguousarray(Ys, float)
    N, nq = Ys.shape[0], system.nq
    # torques: the PID law (M15, compiled from core/pid.py) or the motion's constant torque
    u = np.empty((N, 2))
    k.pid_torques_batch(Ys, nq, G, np.asarray(U, float), u)
    qdd = None
    if not system.effects.has_dt:
        Urows = np.tile(np.asarray(U, float), (N, 1))
        if not system.effects.finger_dynamics:
            # prescribed joints: (θ1, θ2, θ̇1, θ̇2, θ̈1, θ̈2) at each sample time, U[6:12] of each row
            Urows[:, 6:12] = [inputs.joint_motion(float(t)) for t in ts]
        ydot = np.empty_like(Ys)
        getattr(k, f"rhs_batch_{fp.variant}")(Ys, fp.P, Urows, G, ydot)
        qdd = ydot[:, nq : 2 * nq]
    return sample_rows(ts, system.evaluate_batch(ts, Ys, inputs, u, qdd), inputs)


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
            return (
                "its step size fell below the spacing of floating-point numbers at this "
                "time (it cannot resolve the solution here)"
            )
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
