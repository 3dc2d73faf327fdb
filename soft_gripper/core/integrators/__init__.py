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
               (a prescribed joint motion evaluated inside it);
               the default (:data:`DEFAULT_INTEGRATOR`)
=============  ====================================================  ========

``rodas4`` is no ``OdeSolver``: its registry entry has no class and
:func:`make_integrator` refuses it; :func:`~soft_gripper.core.simulation.simulate`
runs it through the same segment-stepper contract as the others
(:class:`~soft_gripper.core.steppers.Rodas4Segments`: the same counters
nfev, njev, nlu, steps, validity checked after every accepted step inside
the kernel, dense output at the sample times).

The fixed-step Rosenbrock-W method was called ``ros2`` (its name in the
literature) until that clashed with ROS 2 in a ROS 2 package; the old name is
refused with a message naming the new one (:data:`RENAMED`,
:func:`check_name`).
"""
from __future__ import annotations

import importlib
from collections.abc import MutableMapping

#: name -> (module, class, kind); the classes are imported on first use, so
#: that a command that never builds an OdeSolver (``--help``, ``predict``,
#: ``simulate`` with rodas4) does not pay for importing scipy.integrate
_REGISTRY = {
    "rk4": (".fixed_step", "RK4", "fixed"),
    "rosenbrock_w2": (".fixed_step", "RosenbrockW2", "fixed"),
    "rk45": ("scipy.integrate", "RK45", "adaptive"),
    "dop853": ("scipy.integrate", "DOP853", "adaptive"),
    "radau": ("scipy.integrate", "Radau", "adaptive"),
    "bdf": ("scipy.integrate", "BDF", "adaptive"),
    "lsoda": ("scipy.integrate", "LSODA", "adaptive"),
    "rodas4": (None, None, "compiled"),
}


class _Registry(MutableMapping):
    """``name -> (class, kind)``, the class imported when first looked up.

    An entry assigned here (a user's own ``OdeSolver``, or a test's stand-in)
    takes precedence over the built-in one of the same name; deleting it
    restores the built-in.
    """

    def __init__(self):
        self._own = {}

    def __setitem__(self, name, value):
        cls, kind = value
        self._own[name] = (cls, kind)

    def __delitem__(self, name):
        if name in self._own:
            del self._own[name]
        elif name in _REGISTRY:
            raise KeyError(f"{name!r} is a built-in integrator and cannot be removed")
        else:
            raise KeyError(name)

    def __getitem__(self, name):
        if name in self._own:
            return self._own[name]
        module, cls, kind = _REGISTRY[name]
        if module is None:
            return None, kind
        return getattr(importlib.import_module(module, __package__), cls), kind

    def __iter__(self):
        return iter(list(_REGISTRY) + [n for n in self._own if n not in _REGISTRY])

    def __len__(self):
        return len(set(_REGISTRY) | set(self._own))


#: name -> (class, kind)
INTEGRATORS = _Registry()


def integrator_kind(name: str) -> str:
    """``"fixed" | "adaptive" | "compiled"`` for a known name, without importing its class."""
    if name in INTEGRATORS._own:
        return INTEGRATORS._own[name][1]
    return _REGISTRY[name][2]


def __getattr__(name):
    # RK4, RosenbrockW2, FixedStepSolver subclass scipy's OdeSolver: imported on demand
    if name in ("RK4", "RosenbrockW2", "FixedStepSolver"):
        from . import fixed_step
        return getattr(fixed_step, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: The integrator of a scene that names none (``integrator:`` absent), for every
#: scene: dynamic and prescribed fingers alike (the compiled Rodas4 follows a
#: prescribed joint motion inside its kernel).  docs/accuracy.md (work–precision,
#: ``bench/work_precision.py``): on Table II at rtol 1e-6 it is 20× faster than
#: bdf and 30× faster than radau with smaller errors.
DEFAULT_INTEGRATOR = "rodas4"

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
    kind = integrator_kind(name)
    if kind == "compiled":
        raise ValueError(f"integrator {name!r} is compiled and runs inside simulate() only "
                         f"(no OdeSolver object)")
    if kind == "fixed":
        h = DEFAULT_STEP_S[name] if step_s is None else float(step_s)
        if not h > 0:
            raise ValueError(f"step_s = {step_s!r}: must be > 0 s")
        cls = INTEGRATORS[name][0]
        kw = {"jac": jac} if name == "rosenbrock_w2" else {}
        return cls(fun, t0, y0, t_bound, step_s=h, **kw)
    rtol = DEFAULT_RTOL if rtol is None else float(rtol)
    if not rtol > 0:
        raise ValueError(f"rtol = {rtol!r}: must be > 0")
    kw = {"rtol": rtol, "atol": rtol * 1e-3 if atol is None else atol}
    if jac is not None and name in ("radau", "bdf", "lsoda"):
        kw["jac"] = jac
    return INTEGRATORS[name][0](fun, t0, y0, t_bound, **kw)


__all__ = ["INTEGRATORS", "RENAMED", "check_name", "make_integrator", "RK4", "RosenbrockW2",
           "FixedStepSolver", "DEFAULT_INTEGRATOR", "DEFAULT_RTOL", "DEFAULT_STEP_S",
           "integrator_kind"]
