"""Analytic Jacobian and the compiled fast path of the pinch dynamics.

Two implementations of the same mathematics:

* the *reference* right-hand side is :meth:`PinchSystem.rhs` (hand-written
  numpy/scalar code); its analytic Jacobian :func:`python_jacobian` runs the
  straight-line code of :mod:`soft_gripper.core.generated.dynamics` (derived with
  sympy from docs/model.md by ``tools/gen_dynamics.py``, see its docstring for why
  generated rather than hand-differentiated) in plain Python;
* the *fast path* :class:`FastPinch` runs the same generated code compiled
  by numba (``cache=True``: compiled once per checkout by ``make venv``'s
  ``python -m soft_gripper.precompile``, then loaded from ``__pycache__``;
  the kernels of ``soft-gripper simulate`` also ahead of time into an
  extension module that loads without numba, see :data:`AOT_KERNELS`),
  plus the stepping loops of
  :mod:`soft_gripper.core.generated.fast_kernels`: fixed-step Rosenbrock-W (ROS2) with the exact
  Jacobian for control periods and adaptive Rodas4 (with the prescribed joint motion
  evaluated at its stage times) for whole motions.

numba is optional: :data:`HAVE_NUMBA` says whether it is installed, and
everything here falls back to (or is only defined for) the reference path
without it.  Tests check that both paths agree to rounding.

Vectors passed to the generated code (layouts are fixed by the generator):
``P`` (:func:`param_vector`), ``U`` (:func:`input_vector`), ``G``
(:func:`pid_vector`: the PID and the joint friction) and, for the Rodas4 kernels, ``Q`` (:func:`ramp_vector`).
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import json
import math
import os
import sys

import numpy as np

from .generated import dynamics as _g
from .joint_friction import joint_friction
from .joint_motion import RAMP_VECTOR_SIZE
from .pid import pid_output, pid_partials, pid_zdot

# ``find_spec``, not ``import numba``: importing numba costs ~0.2-0.5 s of a
# command's start-up, and a command served by the ahead-of-time module (or
# by no kernel at all) never needs it
HAVE_NUMBA = importlib.util.find_spec("numba") is not None

#: numba signatures of the kernels of :mod:`.generated.fast_kernels`, by name prefix
#: (the variant suffix ``_dt_dyn`` ... follows; ``pid_torques_batch`` has none).  The same strings serve the
#: build at install (:mod:`soft_gripper.precompile`: JIT cache and the
#: ahead-of-time module) and :func:`preload`; ``::1`` is a C-contiguous array,
#: what every caller passes.
KERNEL_SIGNATURES = {
    "rhs": "(f8[::1], f8[::1], f8[::1], f8[::1], f8[::1])",
    "jac": "(f8[::1], f8[::1], f8[::1], f8[::1], f8[:, ::1])",
    "rhs_batch": "(f8[:, ::1], f8[::1], f8[:, ::1], f8[::1], f8[:, ::1])",
    "rosw2": "(f8[::1], f8[::1], f8[::1], f8[::1], f8, i8, f8[:, ::1], i8[::1], f8[::1])",
    "rodas4s": "(f8, f8, f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8, f8, f8, f8[::1], "
    "i8, f8[::1])",
    "pid_torques_batch": "(f8[:, ::1], i8, f8[::1], f8[::1], f8[:, ::1])",
    "radau": "(f8, f8, f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8, f8[::1], f8, "
    "f8[:, ::1], f8[:, ::1], i8[::1], c16[:, ::1], i8[::1], f8[:, ::1], f8[::1], f8[::1], "
    "f8[:, ::1], f8[::1], f8[::1], i8[::1])",
}

#: kernels compiled ahead of time into :data:`AOT_MODULE` by
#: ``python -m soft_gripper.precompile``: what ``soft-gripper simulate`` needs
#: with the default integrator (the sampled Rodas4 of each variant and the
#: batch right-hand side of the sample rows without d_t), with scipy's
#: (the right-hand side and Jacobian of each variant,
#: :meth:`FastPinch.held_functions`) and with radau (its compiled step of each
#: variant, :mod:`~soft_gripper.core.integrators.compiled_radau`), so that a
#: command-line run loads neither numba nor a JIT cache
AOT_KERNELS = (
    "rodas4s_dt_dyn",
    "rodas4s_nodt_dyn",
    "rodas4s_dt_pre",
    "rodas4s_nodt_pre",
    "rhs_batch_nodt_dyn",
    "rhs_batch_nodt_pre",
    "pid_torques_batch",
) + tuple(
    f"{k}_{v}"
    for k in ("rhs", "jac", "radau")
    for v in ("dt_dyn", "nodt_dyn", "dt_pre", "nodt_pre")
)

#: the ahead-of-time module (an extension beside this file) and its stamp
AOT_MODULE = "_fast_aot"
_HERE = os.path.dirname(os.path.abspath(__file__))
AOT_STAMP = os.path.join(_HERE, AOT_MODULE + ".json")
#: the sources the compiled kernels are built from: a change to any of them
#: makes the ahead-of-time module stale (it is then not used)
KERNEL_SOURCES = (
    os.path.join("generated", "dynamics.py"),
    "_fast_common.py",
    os.path.join("generated", "fast_kernels.py"),
)


def kernel_source_hash() -> str:
    """sha256 over :data:`KERNEL_SOURCES`, the signatures and :data:`AOT_KERNELS`."""
    h = hashlib.sha256()
    for name in KERNEL_SOURCES:
        with open(os.path.join(_HERE, name), "rb") as fh:
            h.update(fh.read())
    h.update(json.dumps([KERNEL_SIGNATURES, AOT_KERNELS], sort_keys=True).encode())
    return h.hexdigest()


def _load_aot():
    """The ahead-of-time module if it is built and matches the sources, else None."""
    try:
        with open(AOT_STAMP) as fh:
            stamp = json.load(fh)
    except (OSError, ValueError):
        return None
    if stamp.get("sha256") != kernel_source_hash():
        print(
            "soft_gripper: the ahead-of-time kernels are stale (the kernel sources "
            "changed); using numba's JIT -- run `python -m soft_gripper.precompile` "
            "(make venv does)",
            file=sys.stderr,
        )
        return None
    try:
        return importlib.import_module(f"{__package__}.{AOT_MODULE}")
    except ImportError:
        return None


def generated_digest() -> str:
    """sha256 of the generated dynamics module as installed (what the kernels stamp)."""
    import hashlib

    with open(_g.__file__, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


def check_kernels_stamp(stamp: str) -> None:
    """Refuse kernels generated from another ``generated/dynamics.py`` than this one.

    numba's on-disk cache of the kernels is keyed on the kernel file only, so
    kernels older than the dynamics they inline would silently run the old
    model; ``tools/gen_fast_kernels.py`` stamps the hash to prevent that.
    """
    digest = generated_digest()
    if stamp != digest:
        raise RuntimeError(
            f"soft_gripper/core/generated/fast_kernels.py was generated from another "
            f"dynamics.py (stamped sha256 {stamp[:12]}…, the installed one is {digest[:12]}…): "
            f"run tools/gen_fast_kernels.py to regenerate the kernels"
        )


class _Kernels:
    """The kernels by name: ahead-of-time compiled where built, else numba's JIT.

    Attribute lookup resolves one kernel; :mod:`.generated.fast_kernels` (and with it
    numba) is imported only when a kernel outside the ahead-of-time module is
    asked for.
    """

    def __init__(self):
        self._aot = _load_aot()
        self._jit = None

    @property
    def aot(self):
        """The ahead-of-time module, or None."""
        return self._aot

    def jit(self):
        """:mod:`.generated.fast_kernels` (imported, and so compiled or loaded, here).

        Raises RuntimeError without numba, or when the kernels' stamp is not the
        hash of the generated dynamics (:func:`check_kernels_stamp`).
        """
        if self._jit is None:
            if not HAVE_NUMBA:
                raise RuntimeError("the compiled fast path needs numba (pip install numba)")
            from .generated import fast_kernels

            check_kernels_stamp(fast_kernels._GENERATED_SHA256)
            self._jit = fast_kernels
        return self._jit

    def __getattr__(self, name):
        if name.startswith("_"):
            raise AttributeError(name)
        if self._aot is not None and name in AOT_KERNELS:
            return getattr(self._aot, name)
        return getattr(self.jit(), name)


_kernels = None


def kernels():
    """The compiled kernels (:class:`_Kernels`): ``kernels().rodas4s_dt_dyn`` ..."""
    global _kernels
    if _kernels is None:
        if not HAVE_NUMBA and _load_aot() is None:
            raise RuntimeError("the compiled fast path needs numba (pip install numba)")
        _kernels = _Kernels()
    return _kernels


def kernel_signature(name: str) -> str:
    """The numba signature string of kernel ``name`` (e.g. ``rodas4s_dt_dyn``)."""
    if name in KERNEL_SIGNATURES:
        return KERNEL_SIGNATURES[name]
    prefix = name.rsplit("_", 2)[0]
    return KERNEL_SIGNATURES[prefix]


def preload(effects, settings="rodas4") -> float:
    """Load the kernels a ``simulate`` run of these effects will call; the seconds it took.

    ``settings`` is the run's resolved
    :class:`~soft_gripper.core.integrators.Settings` (or an integrator's
    name): its record names the kernels it needs
    (:func:`needed_kernels` of its ``kernels``).
    With the ahead-of-time module that is an attribute lookup; with the JIT
    it imports numba and loads the kernels from numba's cache (or compiles
    them) -- which ``simulate`` would otherwise do inside its own wall time.
    Nothing to load (0.0) without a compiled path.
    """
    import time

    t0 = time.perf_counter()
    record = getattr(settings, "record", None)
    if record is None:
        from .integrators import lookup

        record = lookup(settings)
    names = needed_kernels(record.kernels, variant(effects), effects.has_dt)
    try:
        k = kernels()
    except RuntimeError:
        return 0.0
    for name in names:
        f = getattr(k, name, None)
        if f is not None and hasattr(f, "compile"):  # a JIT dispatcher
            f.compile(kernel_signature(name))
    return time.perf_counter() - t0


def needed_kernels(templates, variant_name: str, has_dt: bool) -> tuple:
    """The kernel names a run of these effects needs, from an integrator record's
    ``kernels`` templates: ``{variant}`` is the effects' variant (:func:`variant`), and a
    template ending in ``?nodt`` is needed without tangential deformation only."""
    out = []
    for k in templates:
        k, _, cond = k.partition("?")
        if cond == "nodt" and has_dt:
            continue
        out.append(k.format(variant=variant_name))
    return tuple(out)


def variant(effects) -> str:
    """Name of the generated variant for these effects."""
    return f"{'dt' if effects.has_dt else 'nodt'}_{'dyn' if effects.finger_dynamics else 'pre'}"


def param_vector(system) -> np.ndarray:
    """``P`` of the generated code for a :class:`PinchSystem` (effects folded in)."""
    p, eff = system.params, system.effects
    al = p.alpha
    pos = eff.rolling_stabilisation == "position"
    vals = dict(
        a=p.a,
        E=p.E,
        cn=p.c_n if eff.viscosity else 0.0,
        ct=p.c_t if (eff.viscosity and eff.has_dt) else 0.0,
        L=p.L,
        dfi=p.d_fi,
        W=p.W_fi,
        Wobj=p.W_obj,
        m=p.m,
        Iobj=p.I_obj,
        If=p.I_f,
        kH1=2.0 * al,
        kH0=al * al,
        kR1=2.0 * al if pos else p.beta,
        kR0=al * al if pos else 0.0,
        grav=p.g if eff.gravity else 0.0,
        sigma=eff.sigma if eff.has_dt else 0.0,
        rad=1.0 if eff.fingertip_model == "radial" else 0.0,
        kap1=system.kappa[0],
        kap2=system.kappa[1],
    )
    return np.array([vals[n] for n in _g.P_NAMES], float)


def input_vector(system, t: float, inputs) -> np.ndarray:
    """``U`` of the generated code: torques, external force, prescribed joints."""
    U = np.zeros(len(_g.U_NAMES))
    eff = system.effects
    if eff.finger_dynamics and eff.controller != "pid":
        U[0], U[1] = float(inputs.torque[0]), float(inputs.torque[1])
    if eff.external_force:
        U[2], U[3] = float(inputs.force[0]), float(inputs.force[1])
        U[4], U[5] = float(inputs.force_point[0]), float(inputs.force_point[1])
    if not eff.finger_dynamics:
        if inputs.joint_motion is None:
            raise ValueError("prescribed fingers (finger_dynamics: false) need inputs.joint_motion")
        U[6:12] = inputs.joint_motion(t)
    return U


def ramp_vector(system, t: float, inputs) -> np.ndarray:
    """``Q`` of the Rodas4 kernels: the prescribed joint motion of the segment starting at t.

    Zeros (7,) for dynamic fingers; with prescribed fingers the minimum-jerk ramp of
    the motion active at ``t`` (:meth:`~soft_gripper.core.joint_motion.JointSchedule.
    ramp_vector`), which the kernels evaluate at every stage time.

    Raises
    ------
    ValueError
        Prescribed fingers whose ``inputs.joint_motion`` is not a
        :class:`~soft_gripper.core.joint_motion.JointSchedule` (an arbitrary callable
        cannot be evaluated inside the compiled kernels).
    """
    if system.effects.finger_dynamics:
        return np.zeros(RAMP_VECTOR_SIZE)
    ramp = getattr(inputs.joint_motion, "ramp_vector", None)
    if ramp is None:
        raise ValueError(
            f"the compiled Rodas4 evaluates the scene's minimum-jerk joint "
            f"schedule (a JointSchedule); inputs.joint_motion is "
            f"{inputs.joint_motion!r}: use radau or bdf for another motion"
        )
    return np.asarray(ramp(t), float)


#: length of ``G``: the PID's 9 entries, then the joint friction's 3
G_SIZE = 12


def pid_vector(system, inputs) -> np.ndarray:
    """``G`` (12,): [enabled, p, d, i, u_clamp, i_clamp, antiwindup, θ_d1, θ_d2] (PidGains;
    zeros without the PID), then the joint friction [b_joint, tau_c, v_eps] (M10′).

    The friction entries are zero without it and with prescribed fingers (a
    given joint motion; the kernels then compute no friction).
    """
    G = np.zeros(G_SIZE)
    if system.effects.controller == "pid":
        g = system.gains
        G[:9] = (
            1.0,
            g.p,
            g.d,
            g.i,
            g.u_clamp,
            g.i_clamp,
            float(g.antiwindup),
            float(inputs.theta_d[0]),
            float(inputs.theta_d[1]),
        )
    p = system.params
    G[11] = p.v_eps
    if system.effects.finger_dynamics and p.has_joint_friction:
        G[9], G[10] = p.b_joint, p.tau_c
    return G


def _full(system, y):
    nq = system.nq
    q9, qd9 = np.zeros(9), np.zeros(9)
    idx = list(system.coords)
    q9[idx] = y[:nq]
    qd9[idx] = y[nq : 2 * nq]
    return q9, qd9


def _pid_derivs(system, y, G, U):
    """The PID law (:mod:`~soft_gripper.core.pid`) as the kernels' ``pid_torques``
    applies it: torques into U, returns (zd, D)."""
    nq = system.nq
    zd, D = np.zeros(2), np.zeros((2, 4))
    if G[0] == 0.0:
        return zd, D
    for i in range(2):
        e = y[3 + i] - G[7 + i]
        u, uu = pid_output(G[1], G[2], G[3], G[4], e, y[nq + 3 + i], y[2 * nq + i])
        zd[i] = pid_zdot(G[4], G[5], G[6], e, y[2 * nq + i], uu)
        U[i] = u
        D[i] = pid_partials(G[1], G[2], G[3], G[4], e, uu, zd[i])
    return zd, D


def _friction(system, y, G, U):
    """The joint friction (M10′) as the kernels' ``joint_friction_torques`` applies it:
    added to the torques in U, returns its derivatives (2,) in the joint rates."""
    Df = np.zeros(2)
    if G[9] == 0.0 and G[10] == 0.0:
        return Df
    for i in range(2):
        tf, Df[i] = joint_friction(G[9], G[10], G[11], y[system.nq + 3 + i])
        U[i] += tf
    return Df


def python_rhs(system, t, y, inputs) -> np.ndarray:
    """ẏ from the generated code in plain Python (for the agreement tests)."""
    y = np.asarray(y, float)
    v = variant(system.effects)
    nq = system.nq
    P, U, G = param_vector(system), input_vector(system, t, inputs), pid_vector(system, inputs)
    zd, _ = _pid_derivs(system, y, G, U)
    _friction(system, y, G, U)
    q9, qd9 = _full(system, y)
    out = np.empty(system.ny)
    out[:nq] = y[nq : 2 * nq]
    qdd = np.zeros(nq)
    getattr(_g, f"qdd_{v}")(q9, qd9, P, U, qdd)
    out[nq : 2 * nq] = qdd
    out[2 * nq :] = zd[: system.nz]
    return out


def python_jacobian(system, t, y, inputs) -> np.ndarray:
    """∂ẏ/∂y (ny, ny), analytic, from the generated code in plain Python."""
    y = np.asarray(y, float)
    v = variant(system.effects)
    nq, ny = system.nq, system.ny
    P, U, G = param_vector(system), input_vector(system, t, inputs), pid_vector(system, inputs)
    _, D = _pid_derivs(system, y, G, U)
    Df = _friction(system, y, G, U)
    q9, qd9 = _full(system, y)
    B = np.zeros((nq, 2 * nq + 8))  # ∂q̈/∂[q, q̇, u1, u2, U[6:12]]
    getattr(_g, f"jac_{v}")(q9, qd9, P, U, B)
    J = np.zeros((ny, ny))
    J[:nq, nq : 2 * nq] = np.eye(nq)
    J[nq : 2 * nq, : 2 * nq] = B[:, : 2 * nq]
    if system.nz:
        for i in range(2):
            c = B[:, 2 * nq + i]
            J[nq : 2 * nq, 3 + i] += c * D[i, 0]
            J[nq : 2 * nq, nq + 3 + i] += c * D[i, 1]
            J[nq : 2 * nq, 2 * nq + i] += c * D[i, 2]
            J[2 * nq + i, 3 + i] = D[i, 3]
    for i in range(2):  # the friction torque's rate dependence, through ∂q̈/∂u
        J[nq : 2 * nq, nq + 3 + i] += B[:, 2 * nq + i] * Df[i]
    return J


class FastPinch:
    """Compiled right-hand side, Jacobian and steppers for one :class:`PinchSystem`.

    The parameters are frozen at construction; the inputs are read at each
    call (``U``/``G`` vectors are rebuilt, ~2 µs).
    """

    def __init__(self, system):
        self._k = kernels()
        self.system = system
        self.variant = variant(system.effects)
        self.P = param_vector(system)

    # the kernels are looked up when first used: a run that only needs the
    # sampled Rodas4 (ahead-of-time) never imports the JIT module
    @functools.cached_property
    def _rhs(self):
        return getattr(self._k, f"rhs_{self.variant}")

    @functools.cached_property
    def _jac(self):
        return getattr(self._k, f"jac_{self.variant}")

    @functools.cached_property
    def _rosw2(self):
        return getattr(self._k, f"rosw2_{self.variant}", None)

    def vectors(self, t, inputs):
        return input_vector(self.system, t, inputs), pid_vector(self.system, inputs)

    def rhs(self, t, y, inputs) -> np.ndarray:
        U, G = self.vectors(t, inputs)
        out = np.empty(self.system.ny)
        self._rhs(np.asarray(y, float), self.P, U, G, out)
        return out

    def jacobian(self, t, y, inputs) -> np.ndarray:
        U, G = self.vectors(t, inputs)
        n = self.system.ny
        J = np.empty((n, n))
        self._jac(np.asarray(y, float), self.P, U, G, J)
        return J

    def held_functions(self, t0: float, inputs):
        """``(fun, jac)`` of one piece of held input, compiled: what an ``OdeSolver`` calls.

        ``fun(t, y)`` is ẏ (ny,) and ``jac(t, y)`` ∂ẏ/∂y (ny, ny), the kernels
        ``rhs_<variant>`` and ``jac_<variant>`` with ``U`` and ``G`` built once
        for the piece (:meth:`vectors` at ``t0``; the inputs are held between
        jumps, :func:`~soft_gripper.core.simulation.held_segments`), except a
        prescribed joint motion, written into ``U[6:12]`` at every ``t`` (the
        one time dependence of :func:`input_vector`).  Each call costs a few
        µs against ~70 µs for :meth:`PinchSystem.rhs`; both compute the same
        generated model (``test/core/test_jacobian.py``).
        """
        U, G = self.vectors(t0, inputs)
        P, ny = self.P, self.system.ny
        rhs_k, jac_k = self._rhs, self._jac
        motion = None if self.system.effects.finger_dynamics else inputs.joint_motion

        def fun(t, y):
            if motion is not None:
                U[6:12] = motion(t)
            out = np.empty(ny)
            rhs_k(np.ascontiguousarray(y, float), P, U, G, out)
            return out

        def jac(t, y):
            if motion is not None:
                U[6:12] = motion(t)
            J = np.empty((ny, ny))
            jac_k(np.ascontiguousarray(y, float), P, U, G, J)
            return J

        return fun, jac

    def rosenbrock_w2(self, y, U, G, h: float, nsteps: int, jac_every: int = 10):
        """``nsteps`` fixed Rosenbrock-W (ROS2) steps of ``h`` with inputs held: (y, nfev).

        The Jacobian and the LU factors of I − γhJ persist in this object
        between calls and are refreshed every ``jac_every`` steps, as in
        :class:`~soft_gripper.core.integrators.RosenbrockW2`.  Time-independent
        inputs only (dynamic fingers).
        """
        if not self.system.effects.finger_dynamics:
            raise ValueError("the compiled Rosenbrock-W loop needs finger_dynamics: true")
        n = self.system.ny
        if getattr(self, "_W", None) is None:
            self._W = np.empty((n, n))
            self._piv = np.empty(n, dtype=np.int64)
            self._ros2_state = np.array([math.inf, 1.0, 0.0])
        self._ros2_state[1] = float(jac_every)
        return self._rosw2(
            np.asarray(y, float),
            self.P,
            U,
            G,
            float(h),
            int(nsteps),
            self._W,
            self._piv,
            self._ros2_state,
        )

    def reset_jacobian(self) -> None:
        """Force a Jacobian refresh at the next Rosenbrock-W step."""
        if getattr(self, "_ros2_state", None) is not None:
            self._ros2_state[0] = math.inf


_FAST_CACHE: dict = {}


def fast_for(system):
    """A cached :class:`FastPinch` for ``system`` (or None without numba)."""
    if not HAVE_NUMBA and kernels().aot is None:
        return None
    key = id(system)
    fp = _FAST_CACHE.get(key)
    if fp is None or fp.system is not system:
        fp = FastPinch(system)
        _FAST_CACHE[key] = fp
    return fp


__all__ = [
    "HAVE_NUMBA",
    "AOT_KERNELS",
    "KERNEL_SIGNATURES",
    "kernel_source_hash",
    "preload",
    "FastPinch",
    "fast_for",
    "python_jacobian",
    "python_rhs",
    "param_vector",
    "input_vector",
    "pid_vector",
    "ramp_vector",
    "variant",
    "kernels",
]
