"""Integrators behind one contract: scipy's ``OdeSolver``.

Every integrator is an :class:`scipy.integrate.OdeSolver`: ``step()``,
``status`` (``"running" | "finished" | "failed"``), ``t``, ``y``,
``dense_output()`` and the counters ``nfev``, ``njev``, ``nlu``.  scipy's
own RK45, DOP853, Radau, BDF and LSODA are used as they are; the fixed-step
methods of this package (:class:`RK4`, :class:`RosenbrockW2`) subclass the same base.

=============  ====================================================  ========
name           method                                                step
=============  ====================================================  ========
rk4            classical explicit Runge–Kutta, order 4 (Hairer–      fixed
               Nørsett–Wanner I, §II.1)
rosenbrock_w2  2-stage L-stable Rosenbrock-W method, Verwer et al.'s fixed
               ROS2: order 2 for any Jacobian approximation (Verwer
               et al. 1999; Hairer–Wanner II, §IV.7)
rk45           Dormand–Prince 5(4), scipy                            adaptive
dop853         Dormand–Prince 8(5,3), scipy                          adaptive
radau          Radau IIA order 5, scipy (Hairer–Wanner II, §IV.8)    adaptive
bdf            variable-order BDF 1–5, scipy                         adaptive
lsoda          Adams/BDF switching (ODEPACK), scipy                  adaptive
rodas4         Rodas4, 6-stage L-stable Rosenbrock order 4(3) with   adaptive
               the analytic Jacobian and dense output (Hairer–Wanner
               II, §VI.4), compiled with numba: :func:`simulate` runs
               it as one kernel call per constant-input segment
               (dynamic fingers only)
=============  ====================================================  ========

``rodas4`` is no ``OdeSolver``: its registry entry has no class and
:func:`make_integrator` refuses it; :func:`~soft_gripper.core.simulation.simulate`
runs it through the same segment-stepper contract as the others
(:class:`~soft_gripper.core.simulation.Rodas4Segments`: the same counters
nfev, njev, nlu, steps, validity checked after every accepted step inside
the kernel, dense output at the sample times).

The fixed-step Rosenbrock-W method was called ``ros2`` (its name in the
literature) until that clashed with ROS 2 in a ROS 2 package; the old name is
refused with a message naming the new one (:data:`RENAMED`,
:func:`check_name`).
"""
from __future__ import annotations

from scipy.integrate import BDF, DOP853, LSODA, RK45, Radau

from .fixed_step import RK4, FixedStepSolver, RosenbrockW2

#: name -> (class, kind)
INTEGRATORS = {
    "rk4": (RK4, "fixed"),
    "rosenbrock_w2": (RosenbrockW2, "fixed"),
    "rk45": (RK45, "adaptive"),
    "dop853": (DOP853, "adaptive"),
    "radau": (Radau, "adaptive"),
    "bdf": (BDF, "adaptive"),
    "lsoda": (LSODA, "adaptive"),
    "rodas4": (None, "compiled"),
}

#: Defaults per integrator: rtol/atol for adaptive methods, step for fixed ones.
DEFAULT_RTOL = 1e-6
DEFAULT_STEP_S = {"rk4": 1e-5, "rosenbrock_w2": 1e-3}

#: Old integrator names -> new ones (refused with a message naming the new one).
RENAMED = {"ros2": "rosenbrock_w2"}


def check_name(name: str, where: str = "integrator") -> str:
    """``name`` if it is a known integrator; else ValueError naming the known ones.

    A renamed integrator (:data:`RENAMED`) gets a message with its new name.
    ``where`` says which key or parameter held the name.
    """
    if name in INTEGRATORS:
        return name
    if name in RENAMED:
        raise ValueError(f"{where} {name!r} was renamed {RENAMED[name]!r} (Verwer et al.'s "
                         f"2-stage Rosenbrock-W method ROS2; the short name clashed with ROS 2)")
    raise ValueError(f"{where} {name!r} is unknown (known: {', '.join(INTEGRATORS)})")


def make_integrator(name: str, fun, t0: float, y0, t_bound: float, *, rtol: float | None = None,
                    atol=None, step_s: float | None = None, jac=None):
    """Build the integrator called ``name``.

    Parameters
    ----------
    name : str
        A key of :data:`INTEGRATORS`.
    fun : callable ``(t, y) -> ydot``
    rtol, atol
        Tolerances of adaptive methods (``atol`` scalar or per component).
    step_s : float
        Step of fixed-step methods, s.
    jac : callable ``(t, y) -> ndarray (n, n)``, optional
        Jacobian of ``fun`` (rosenbrock_w2, radau, bdf, lsoda); finite differences if None.

    Raises
    ------
    ValueError
        Unknown name, or a tolerance/step that is not positive.
    """
    check_name(name)
    cls, kind = INTEGRATORS[name]
    if kind == "compiled":
        raise ValueError(f"integrator {name!r} is compiled and runs inside simulate() only "
                         f"(no OdeSolver object)")
    if kind == "fixed":
        h = DEFAULT_STEP_S[name] if step_s is None else float(step_s)
        if not h > 0:
            raise ValueError(f"step_s = {step_s!r}: must be > 0 s")
        kw = {"jac": jac} if name == "rosenbrock_w2" else {}
        return cls(fun, t0, y0, t_bound, step_s=h, **kw)
    rtol = DEFAULT_RTOL if rtol is None else float(rtol)
    if not rtol > 0:
        raise ValueError(f"rtol = {rtol!r}: must be > 0")
    kw = {"rtol": rtol, "atol": rtol * 1e-3 if atol is None else atol}
    if jac is not None and name in ("radau", "bdf", "lsoda"):
        kw["jac"] = jac
    return cls(fun, t0, y0, t_bound, **kw)


__all__ = ["INTEGRATORS", "RENAMED", "check_name", "make_integrator", "RK4", "RosenbrockW2",
           "FixedStepSolver",
           "DEFAULT_RTOL", "DEFAULT_STEP_S"]
