"""Integrators as records: what each method is and what it can do.

As scipy's ``solve_ivp`` methods carry what they can do, each integrator here
is one :class:`IntegratorRecord` in :data:`INTEGRATORS`: its name, kind
(``fixed | adaptive | compiled``), the factory of its ``OdeSolver``, whether it
takes a Jacobian, its linear stability function (explicit fixed-step methods),
its default step or tolerances and the compiled kernels it needs.  Every
consumer asks the record; none compares the name to literals.

The settings of a run are resolved once (:func:`resolve_settings`: the scene's
``integrator:`` block, then the caller's overrides) into one frozen
:class:`Settings`, which is passed on to the kernels' preload, the loop, the
steppers and the factory.  Its checks (``rtol > 0``, ``atol = 1e-3 rtol`` by
default, ``step_s > 0``) are made there and nowhere else, and it carries what the
consumers need as data (the ``OdeSolver`` class and its keyword arguments, the
record's kernel templates), so that none of them calls back into this module.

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
radau          Radau IIA order 5, scipy's method (Hairer–Wanner II,  adaptive
               §IV.8), each step one compiled kernel call where the
               kernels load (:mod:`.compiled_radau`), else scipy's
bdf            variable-order BDF 1–5, scipy                         adaptive
lsoda          Adams/BDF switching (ODEPACK), scipy                  adaptive
rodas4         Rodas4, 6-stage L-stable Rosenbrock order 4(3) with   adaptive
               the analytic Jacobian and dense output (Hairer–Wanner
               II, §VI.4), compiled with numba: :func:`simulate` runs
               it as one kernel call per constant-input segment
               (a prescribed joint motion evaluated inside it);
               the default (:data:`DEFAULT_INTEGRATOR`)
=============  ====================================================  ========

``rodas4`` is no ``OdeSolver``: its record has no factory and
:func:`make_integrator` refuses it;
:func:`~soft_gripper.core.simulation.simulate` runs it through the same
segment-stepper contract as the others
(:class:`~soft_gripper.core.steppers.Rodas4Segments`).

A method that takes a Jacobian gets the system's analytic one by default
(``Settings.jacobian == "analytic"``); ``"finite-difference"`` opts out
(the method then differentiates numerically itself), and a method that takes
none runs with ``"none"``.

The fixed-step Rosenbrock-W method was called ``ros2`` (its name in the
literature) until that clashed with ROS 2 in a ROS 2 package; the old name is
refused with a message naming the new one (:data:`RENAMED`, :func:`lookup`).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import MutableMapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Callable, Optional

import numpy as np

#: Relative tolerance of the adaptive methods when neither the scene nor the caller sets one.
DEFAULT_RTOL = 1e-6
#: ``atol = ATOL_PER_RTOL * rtol`` when no atol is set: the states are ~0.01-0.1 (m, rad), so
#: an absolute error of 1e-3 rtol is the relative one on a 1 mm / 1 mrad quantity.
ATOL_PER_RTOL = 1e-3

#: what a method that takes a Jacobian can be given: the system's analytic one, or
#: nothing, so that it differentiates numerically itself (the bench's opt-out) ...
JACOBIAN_CHOICES = ("analytic", "finite-difference")
#: ... and what a run reports it used ("none": the method takes no Jacobian)
JACOBIANS = JACOBIAN_CHOICES + ("none",)


@dataclass(frozen=True)
class IntegratorRecord:
    """One integrator and what it can do.

    Attributes
    ----------
    name : str
    kind : {"fixed", "adaptive", "compiled"}
        ``compiled`` runs inside the compiled kernels only (no ``OdeSolver``).
    method : str
        What it is, one line.
    factory : callable or None
        ``() -> OdeSolver class`` (imported on first use, so that a command that
        never builds one does not pay for scipy.integrate); None for ``compiled``.
    takes_jacobian : bool
        It uses ``jac`` (else it differentiates numerically, or needs none).
    stability : str or None
        Key of :data:`~soft_gripper.core.stability.STABILITY_FUNCTIONS`: an
        explicit fixed-step method whose step is checked against its limit.
    default_step_s : float or None
        Step of a fixed-step method, s.
    default_rtol : float or None
        Relative tolerance of an error-controlled method.
    scalar_atol : bool
        It takes a scalar atol only (the compiled kernel).
    kernels : tuple of str
        Compiled kernels a run needs, ``{variant}`` standing for the effects'
        variant (:func:`~soft_gripper.core.fast.variant`); a name ending in
        ``?nodt`` is needed without tangential deformation only
        (:func:`~soft_gripper.core.fast.needed_kernels` reads them).  The default
        is what :class:`~soft_gripper.core.steppers.OdeSolverSegments` calls:
        the compiled right-hand side and Jacobian, and the sampling kernels.
    stiff_rank : int or None
        Suited to the pinch's stiff spectrum (−α, −β, −K_D/I_f, the pads'
        stiffness over the object's mass): suggested after another integrator
        fails, lowest rank first.  None for the explicit methods: on a stiff grasp
        their step is bounded by stability, not accuracy.
    period_kernel : str or None
        A compiled loop of this method for the simulated hardware's control
        periods (:class:`~soft_gripper.core.hardware.SimulatedGripper`), the
        same method with the analytic Jacobian.
    compiled_step : tuple (factory, kernel) or None
        The same method with each step one call of a compiled kernel:
        ``factory() -> OdeSolver class`` taking ``kernel=`` (the kernel
        ``kernel.format(variant=...)``) and ``pinch=(P, U, G, Q)``; used in place
        of :attr:`factory` with the analytic Jacobian wherever the compiled
        pinch loads (:class:`~soft_gripper.core.steppers.OdeSolverSegments`).
    """

    name: str
    kind: str
    method: str
    factory: Optional[Callable[[], Any]] = None
    takes_jacobian: bool = False
    stability: Optional[str] = None
    default_step_s: Optional[float] = None
    default_rtol: Optional[float] = None
    scalar_atol: bool = False
    kernels: tuple = (
        "rhs_{variant}",
        "jac_{variant}",
        "pid_torques_batch",
        "rhs_batch_{variant}?nodt",
    )
    stiff_rank: Optional[int] = None
    period_kernel: Optional[str] = None
    compiled_step: Optional[tuple] = None

    @property
    def compiled(self) -> bool:
        return self.kind == "compiled"

    @property
    def fixed_step(self) -> bool:
        return self.kind == "fixed"

    def solver_class(self):
        """The ``OdeSolver`` class (imported here); ValueError for a compiled method."""
        if self.factory is None:
            raise ValueError(
                f"integrator {self.name!r} is compiled and runs inside "
                f"simulate() only (no OdeSolver object)"
            )
        return self.factory()


def _imported(module: str, cls: str) -> Callable[[], Any]:
    def factory():
        return getattr(importlib.import_module(module, __package__), cls)

    factory.__qualname__ = f"{module}.{cls}"
    return factory


_BUILT_IN = (
    IntegratorRecord(
        "rk4",
        "fixed",
        "classical explicit Runge-Kutta, order 4",
        _imported(".fixed_step", "RK4"),
        stability="rk4",
        default_step_s=1e-5,
    ),
    IntegratorRecord(
        "rosenbrock_w2",
        "fixed",
        "2-stage L-stable Rosenbrock-W (Verwer et al.'s ROS2), order 2",
        _imported(".fixed_step", "RosenbrockW2"),
        takes_jacobian=True,
        default_step_s=1e-3,
        period_kernel="rosw2_{variant}",
    ),
    IntegratorRecord(
        "rk45",
        "adaptive",
        "Dormand-Prince 5(4), scipy",
        _imported("scipy.integrate", "RK45"),
        default_rtol=DEFAULT_RTOL,
    ),
    IntegratorRecord(
        "dop853",
        "adaptive",
        "Dormand-Prince 8(5,3), scipy",
        _imported("scipy.integrate", "DOP853"),
        default_rtol=DEFAULT_RTOL,
    ),
    IntegratorRecord(
        "radau",
        "adaptive",
        "Radau IIA order 5, scipy's method, each step compiled",
        _imported(".lapack_lu", "Radau"),
        takes_jacobian=True,
        default_rtol=DEFAULT_RTOL,
        kernels=IntegratorRecord.kernels + ("radau_{variant}",),
        stiff_rank=2,
        compiled_step=(_imported(".compiled_radau", "CompiledRadau"), "radau_{variant}"),
    ),
    IntegratorRecord(
        "bdf",
        "adaptive",
        "variable-order BDF 1-5, scipy",
        _imported(".lapack_lu", "BDF"),
        takes_jacobian=True,
        default_rtol=DEFAULT_RTOL,
        stiff_rank=4,
    ),
    IntegratorRecord(
        "lsoda",
        "adaptive",
        "Adams/BDF switching (ODEPACK), scipy",
        _imported("scipy.integrate", "LSODA"),
        takes_jacobian=True,
        default_rtol=DEFAULT_RTOL,
        stiff_rank=3,
    ),
    IntegratorRecord(
        "rodas4",
        "compiled",
        "Rodas4 4(3), L-stable Rosenbrock, analytic Jacobian, compiled",
        None,
        takes_jacobian=True,
        default_rtol=DEFAULT_RTOL,
        scalar_atol=True,
        kernels=("rodas4s_{variant}", "pid_torques_batch", "rhs_batch_{variant}?nodt"),
        stiff_rank=1,
    ),
)


class _Registry(MutableMapping):
    """``name -> IntegratorRecord``.

    A record assigned here (a user's own ``OdeSolver``, or a test's stand-in)
    takes precedence over the built-in one of the same name; deleting it
    restores the built-in.
    """

    def __init__(self, records):
        self._built_in = {r.name: r for r in records}
        self._own: dict = {}

    def __setitem__(self, name, record):
        if not isinstance(record, IntegratorRecord):
            raise TypeError(
                f"INTEGRATORS[{name!r}] must be an IntegratorRecord, not {type(record).__name__}"
            )
        self._own[name] = record

    def __delitem__(self, name):
        if name in self._own:
            del self._own[name]
        elif name in self._built_in:
            raise KeyError(f"{name!r} is a built-in integrator and cannot be removed")
        else:
            raise KeyError(name)

    def __getitem__(self, name) -> IntegratorRecord:
        if name in self._own:
            return self._own[name]
        return self._built_in[name]

    def __iter__(self):
        return iter(list(self._built_in) + [n for n in self._own if n not in self._built_in])

    def __len__(self):
        return len(set(self._built_in) | set(self._own))


#: name -> :class:`IntegratorRecord`
INTEGRATORS = _Registry(_BUILT_IN)

#: The integrator of a scene that names none (``integrator:`` absent), for every
#: scene: dynamic and prescribed fingers alike (the compiled Rodas4 follows a
#: prescribed joint motion inside its kernel).  docs/accuracy.md (work–precision,
#: ``bench/work_precision.py``): on Table II at rtol 1e-6 it is 20× faster than
#: bdf and 30× faster than radau with smaller errors.
DEFAULT_INTEGRATOR = "rodas4"

#: Old integrator names -> new ones (refused with a message naming the new one).
RENAMED = {"ros2": "rosenbrock_w2"}


def lookup(name: str, where: str = "integrator") -> IntegratorRecord:
    """The record of ``name``; ValueError naming the known ones (``where`` held the name).

    A renamed integrator (:data:`RENAMED`) gets a message with its new name.
    """
    if name in INTEGRATORS:
        return INTEGRATORS[name]
    if name in RENAMED:
        raise ValueError(
            f"{where} {name!r} was renamed {RENAMED[name]!r} (Verwer et al.'s "
            f"2-stage Rosenbrock-W method ROS2; the short name clashed with ROS 2)"
        )
    raise ValueError(f"{where} {name!r} is unknown (known: {', '.join(INTEGRATORS)})")


def check_name(name: str, where: str = "integrator") -> str:
    """``name`` if it is a known integrator (:func:`lookup`)."""
    return lookup(name, where).name


def suitable_integrators(failed: str) -> tuple:
    """The stiff integrators to try after ``failed`` failed, best first."""
    stiff = [r for r in INTEGRATORS.values() if r.stiff_rank is not None and r.name != failed]
    return tuple(r.name for r in sorted(stiff, key=lambda r: r.stiff_rank))


@dataclass(frozen=True)
class Settings:
    """The integrator settings of one run, resolved once (:func:`resolve_settings`).

    Attributes
    ----------
    record : IntegratorRecord
    rtol : float or None
        Relative tolerance (error-controlled methods; None for fixed-step ones).
    atol : float or tuple of float or None
        Absolute tolerance, scalar or per state component.
    step_s : float or None
        Step, s (fixed-step methods; None for error-controlled ones).
    jacobian : {"analytic", "finite-difference", "none"}
        What the method is given: the system's analytic Jacobian, nothing to
        differentiate itself, or nothing because it takes none.
    solver_class : type or None
        The record's ``OdeSolver`` class, imported when the settings are resolved;
        None for a compiled method (no ``OdeSolver``).
    options : Mapping
        Keyword arguments of ``solver_class`` besides ``jac`` (``step_s``, or
        ``rtol`` and ``atol``); give ``jac=`` too where ``jacobian == "analytic"``.
    compiled_class : type or None
        The class of the record's compiled step (``compiled_step``), imported here,
        where the run has the analytic Jacobian; None otherwise.
    """

    record: IntegratorRecord
    rtol: Optional[float] = None
    atol: Any = None
    step_s: Optional[float] = None
    jacobian: str = "none"
    solver_class: Any = field(init=False, compare=False, repr=False)
    options: Any = field(init=False, compare=False)
    compiled_class: Any = field(init=False, compare=False, repr=False)

    def __post_init__(self):
        # derived from the fields above (also after dataclasses.replace), once
        rec = self.record
        object.__setattr__(self, "solver_class", None if rec.compiled else rec.solver_class())
        step = rec.compiled_step
        compiled = step[0]() if step is not None and self.jacobian == "analytic" else None
        object.__setattr__(self, "compiled_class", compiled)
        kw = (
            {"step_s": self.step_s}
            if self.record.fixed_step
            else {"rtol": self.rtol, "atol": self.atol}
        )
        object.__setattr__(self, "options", MappingProxyType(kw))

    @property
    def name(self) -> str:
        return self.record.name

    @property
    def analytic_jacobian(self) -> bool:
        return self.jacobian == "analytic"

    def to_json(self) -> dict:
        """The ``settings`` entry of ``simulate --json``."""
        atol = self.atol if self.atol is None or np.ndim(self.atol) == 0 else list(self.atol)
        return {"rtol": self.rtol, "atol": atol, "step_s": self.step_s, "jacobian": self.jacobian}


def _positive(value, what: str) -> float:
    v = float(value)
    if not (v > 0 and math.isfinite(v)):
        raise ValueError(f"{what} = {value!r}: must be > 0 and finite")
    return v


def resolve_settings(
    integrator: Optional[str] = None,
    rtol: Optional[float] = None,
    atol=None,
    step_s: Optional[float] = None,
    jacobian=None,
    *,
    scene=None,
    where: str = "integrator",
) -> Settings:
    """One :class:`Settings` from the scene's ``integrator:`` block and the overrides.

    Parameters
    ----------
    integrator, rtol, atol, step_s
        Overrides (None keeps the scene's, then the record's default).
    jacobian : {"analytic", "finite-difference"} or bool, optional
        Default ``"analytic"`` for a method that takes a Jacobian (True is
        ``"analytic"``, False ``"finite-difference"``); a method that takes
        none runs with ``"none"``, whatever is asked.
    scene : soft_gripper.core.scene.IntegratorSettings, optional
        The scene's declared settings (name, rtol, atol, step_s).
    where : str
        What held the name, for the message of an unknown one.

    Raises
    ------
    ValueError
        An unknown integrator, a tolerance or step that is not positive and
        finite, a per-component atol for a method that takes a scalar only, or
        an unknown ``jacobian``.
    """

    def pick(override, key):
        if override is not None:
            return override
        return None if scene is None else getattr(scene, key)

    name = pick(integrator, "name") or DEFAULT_INTEGRATOR
    rec = lookup(name, where)
    if jacobian is None or jacobian is True:
        jacobian = "analytic"
    elif jacobian is False:
        jacobian = "finite-difference"
    if jacobian not in JACOBIAN_CHOICES:
        raise ValueError(f"jacobian = {jacobian!r}: must be 'analytic' or 'finite-difference'")
    if not rec.takes_jacobian:
        jacobian = "none"
    elif rec.compiled:
        jacobian = "analytic"  # the kernel differentiates analytically, always
    if rec.fixed_step:
        h = pick(step_s, "step_s")
        h = rec.default_step_s if h is None else h
        return Settings(rec, step_s=_positive(h, "step_s"), jacobian=jacobian)
    r = pick(rtol, "rtol")
    r = _positive(rec.default_rtol or DEFAULT_RTOL if r is None else r, "rtol")
    a = pick(atol, "atol")
    if a is None:
        a = ATOL_PER_RTOL * r
    elif np.ndim(a) == 0:
        a = _positive(a, "atol")
    else:
        if rec.scalar_atol:
            raise ValueError(f"atol = {a!r}: {rec.name} takes a scalar atol only")
        a = tuple(_positive(v, "atol[]") for v in np.ravel(a))
    return Settings(rec, rtol=r, atol=a, jacobian=jacobian)


def make_integrator(
    name,
    fun,
    t0: float,
    y0,
    t_bound: float,
    *,
    rtol: float | None = None,
    atol=None,
    step_s: float | None = None,
    jac=None,
):
    """Build the ``OdeSolver`` of an integrator.

    Parameters
    ----------
    name : str or Settings
        A key of :data:`INTEGRATORS` (its settings resolved from ``rtol``,
        ``atol``, ``step_s``), or settings already resolved (those three then unused).
    fun : callable ``(t, y) -> ydot``
    rtol, atol
        Tolerances of adaptive methods (``atol`` scalar or per component).
    step_s : float
        Step of fixed-step methods, s.
    jac : callable ``(t, y) -> ndarray (n, n)``, optional
        Jacobian of ``fun``, passed where the method takes one; finite
        differences inside the method if None.

    Raises
    ------
    ValueError
        Unknown name, a compiled method, or a tolerance/step that is not positive.
    """
    settings = (
        name
        if isinstance(name, Settings)
        else resolve_settings(
            name,
            rtol,
            atol,
            step_s,
            jacobian="analytic" if jac is not None else "finite-difference",
        )
    )
    if settings.solver_class is None:
        settings.record.solver_class()  # raises: a compiled method has no OdeSolver
    kw = dict(settings.options)
    if settings.analytic_jacobian and jac is not None:
        kw["jac"] = jac
    return settings.solver_class(fun, t0, y0, t_bound, **kw)


def integrator_kind(name: str) -> str:
    """``"fixed" | "adaptive" | "compiled"`` for a known name, without importing its class."""
    return lookup(name).kind


def __getattr__(name):
    # RK4, RosenbrockW2, FixedStepSolver subclass scipy's OdeSolver: imported on demand
    if name in ("RK4", "RosenbrockW2", "FixedStepSolver"):
        from . import fixed_step

        return getattr(fixed_step, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "INTEGRATORS",
    "IntegratorRecord",
    "Settings",
    "resolve_settings",
    "lookup",
    "RENAMED",
    "check_name",
    "make_integrator",
    "RK4",
    "RosenbrockW2",
    "FixedStepSolver",
    "DEFAULT_INTEGRATOR",
    "DEFAULT_RTOL",
    "ATOL_PER_RTOL",
    "JACOBIANS",
    "JACOBIAN_CHOICES",
    "integrator_kind",
    "suitable_integrators",
]
