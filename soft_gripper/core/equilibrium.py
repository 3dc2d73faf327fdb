"""Open-loop prediction: the object pose at the stationary point of U (docs/model.md §8).

For fixed joint angles the deformations are eliminated with (M3) and (M4′)::

    dn1 = a + W_obj/2 − (O1 − G)·e,     dn2 = a + W_obj/2 − (G − O2)·e
    dt1 = κ1 − GQ1 − a(θ1 − θ),          dt2 = κ2 − GQ2 − a(θ2 + θ)

and Newton solves ∇V(x, y, θ) = 0 for V = U (M7) with the analytic gradient
and Hessian (chain rule through :func:`kinematics.pose_hessians`).  Without
tangential deformation (effect off, or the radial model) d_t is absent and
(M4′) constrain the pose itself: Newton then solves the KKT system of
``min V s.t. R1 = R2 = 0`` for (x, y, θ, μ1, μ2), and stability is judged on
the one-dimensional tangent space of the constraints.

The Hessian's definiteness classifies the stationary point: a *minimum* is a
grasp the fingertips hold with locked joints; a *saddle* is not, and is
returned flagged (``is_grasp`` false), never as if it were one.  When Newton
from the warm start fails, the solver continues from the symmetric grasp
(θ̄, θ̄) toward the target along the branch of minima; where that branch ends
(the saddle-node fold of docs/model.md §8) it raises :class:`NoEquilibrium`.

Two strategies behind one interface do Newton and the classification:
:class:`ReferenceNewton`, readable numpy code on
:meth:`EquilibriumSolver.residual_and_jacobian` (``EquilibriumSolver(fast=False)``),
and, by default when numba is installed, :class:`CompiledNewton`, the
compiled one of :mod:`.generated.fast_equilibrium` (a warm solve ~10–20 µs
instead of ~350 µs).  Both return the local quantities by name
(:class:`Stationary`).  They agree to rounding (1e-12 in the
pose), with the same classification and fold behaviour; iteration counts can
differ where a far warm start backtracks (``test/core/test_equilibrium_fast.py``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import fingertip as ft
from .kinematics import constraints, pose_hessians
from .params import Effects, GripperParams

#: Newton stops when the residual's max-norm is below this (N and N·m).  The
#: forces are O(10–100 N) and summed from terms of that size, so rounding
#: leaves ~1e-12 N; 1e-9 is three orders above that floor.
RESIDUAL_TOL = 1e-10
#: ... or when the full Newton step is below this (m, rad): far below any
#: physical resolution, above the ~1e-16 relative rounding of a 0.1 m pose.
STEP_TOL = 1e-14
MAX_ITERATIONS = 60
#: Hessian eigenvalues within this relative band of zero count as neutral.
NEUTRAL_RTOL = 1e-9
#: Sub-steps of the continuation from the symmetric grasp.
CONTINUATION_STEPS = 40
#: A static grasp needs a squeeze: dn at or below this fraction of the radius a is a
#: fingertip that only touches (undeformed contact, dn = 0 up to rounding ~1e-17 m).
#: There nothing holds the object, and Newton's "stationary point" has a tangential
#: deformation of ~1e11 m (the object fallen without end); 1e-9 of a (1e-11 m for
#: a = 10 mm) is six orders above that rounding and far below any real squeeze.
GRASP_MIN_DN_FRACTION = 1e-9


class NoEquilibrium(ValueError):
    """No valid equilibrium for these joint angles.

    Attributes
    ----------
    theta1, theta2 : float
        The joint angles asked for, rad.
    quantity : str
        What failed (``"dn"``, ``"cap_edge_angle"``, ``"newton"``, ``"fold"``…).
    fingertip : str or None
        ``"right"`` or ``"left"`` where it concerns one fingertip.
    value, limit : float or None
    reason : str
        The message without the joint angles.
    """

    def __init__(self, theta1, theta2, quantity, message, fingertip=None, value=None,
                 limit=None):
        self.theta1, self.theta2 = theta1, theta2
        self.quantity, self.fingertip, self.value, self.limit = quantity, fingertip, value, limit
        self.reason = message      # without the angles: for wrapping in a longer diagnosis
        super().__init__(f"no equilibrium at (theta1, theta2) = ({math.degrees(theta1):.4f}, "
                         f"{math.degrees(theta2):.4f}) deg: {message}")


@dataclass(frozen=True)
class EquilibriumResult:
    """A stationary point of V for given joint angles.

    Attributes
    ----------
    theta1, theta2 : float
        Joint angles, rad.
    x, y, theta : float
        Object pose, m and rad.
    dn, dt, theta_p : ndarray, shape (2,)
        Deformations (m; dt zero when absent) and relative angles (rad),
        order right, left.
    normal_force, tangential_force : ndarray, shape (2,)
        ∂U/∂dn and ∂U/∂dt of each fingertip (N).
    stability : str
        ``"minimum"``, ``"saddle"``, ``"maximum"`` or ``"neutral"``.
    hessian_eigenvalues : ndarray
        Of ∇²V (3,) or of the reduced Hessian (1,) without d_t.
    converged : bool
    iterations : int
        Newton iterations of the final solve (continuation sub-steps included).
    residual : float
        Max-norm of the final residual (N, N·m; m for constraint rows).
    """

    theta1: float
    theta2: float
    x: float
    y: float
    theta: float
    dn: np.ndarray
    dt: np.ndarray
    theta_p: np.ndarray
    normal_force: np.ndarray
    tangential_force: np.ndarray
    stability: str
    hessian_eigenvalues: np.ndarray
    converged: bool
    iterations: int
    residual: float
    method: str = field(default="newton")

    @property
    def is_grasp(self) -> bool:
        """True for a stable equilibrium (a strict minimum)."""
        return self.converged and self.stability == "minimum"

    @property
    def pose(self) -> np.ndarray:
        """(x, y, θ), shape (3,)."""
        return np.array([self.x, self.y, self.theta])

    def to_json(self) -> dict:
        """The documented ``soft-gripper predict --json`` schema."""
        return {"theta_deg": [math.degrees(self.theta1), math.degrees(self.theta2)],
                "x_m": self.x, "y_m": self.y, "theta_obj_rad": self.theta,
                "dn_m": [float(v) for v in self.dn], "dt_m": [float(v) for v in self.dt],
                "theta_p_rad": [float(v) for v in self.theta_p],
                "normal_force_N": [float(v) for v in self.normal_force],
                "tangential_force_N": [float(v) for v in self.tangential_force],
                "stability": self.stability, "is_grasp": self.is_grasp,
                "converged": self.converged, "iterations": self.iterations,
                "residual": self.residual, "method": self.method}


class EquilibriumSolver:
    """Warm-started Newton solver for the static grasp (docs/model.md §8).

    Parameters
    ----------
    params : GripperParams
    effects : Effects
        Only ``gravity``, ``tangential_deformation``, ``fingertip_model`` and
        ``tangential_coupling`` matter (viscosity does not enter statics).
    kappa : (float, float)
        Contact constants of the grasp, m.
    initial_pose : (x, y, θ)
        Starting point of the first solve (default: the paper's Fig. 9(a)).
    fast : bool or None
        Which Newton strategy: the compiled one (:class:`CompiledNewton`,
        numba) or the readable reference (:class:`ReferenceNewton`); None
        (default) means "compiled if numba is available".  Both agree to
        rounding (``test/core/test_equilibrium_fast.py``).

    Notes
    -----
    The strategy does Newton and the classification and hands back the local
    quantities by name (:class:`Stationary`); validity, continuation and the
    result are the solver's, the same for both.
    """

    def __init__(self, params: GripperParams = GripperParams(), effects: Effects = Effects(),
                 kappa=(0.0, 0.0), initial_pose=None, fast=None):
        self.params, self.effects = params, effects
        self.kappa = (float(kappa[0]), float(kappa[1]))
        self.initial_pose = (np.array([0.0, params.L, 0.0]) if initial_pose is None
                             else np.asarray(initial_pose, float))
        self._has_dt = effects.has_dt
        self._radial = effects.fingertip_model == "radial"
        self._sigma = effects.sigma if self._has_dt else 0.0
        if fast is None:
            from .fast import HAVE_NUMBA
            fast = HAVE_NUMBA
        self.fast = bool(fast)
        self.strategy = CompiledNewton(self) if self.fast else ReferenceNewton(self)
        self.reset()

    @property
    def _Q(self):
        """The compiled strategy's parameter vector (for the agreement tests)."""
        return self.strategy.Q

    def reset(self) -> None:
        """Forget the warm start."""
        self._last = np.concatenate([self.initial_pose, np.zeros(0 if self._has_dt else 2)])

    # ---------------------------------------------------------------- model
    def _local(self, th1, th2, pose):
        """Deformations, relative angles and their pose derivatives."""
        p = self.params
        q = [pose[0], pose[1], pose[2], th1, th2, 0.0, 0.0, 0.0, 0.0]
        C, Phi, _, geo = constraints(p, q, [0.0] * 9, self.kappa)
        # with d = 0 in q, C = −(the deformation's expression): d = −C, ∂d/∂p = −Phi
        dn = (-C[0], -C[1])
        dt = (-C[2], -C[3])
        return dn, dt, geo, Phi[:, :3], pose_hessians(geo), C

    def _tip(self, d, dt, thp):
        E = self.params.E
        if self._radial:
            return (ft.radial_gradient_cs(d, E), 0.0, 0.0), (ft.radial_hessian_cs(d, E),
                                                              0.0, 0.0, 0.0, 0.0, 0.0)
        c, tau = math.cos(thp), math.tan(thp)
        return (ft.parallel_gradient_cs(d, dt, c, tau, E, self._sigma),
                ft.parallel_hessian_cs(d, dt, c, tau, E, self._sigma))

    def residual_and_jacobian(self, th1, th2, z):
        """Stationarity residual F(z) and its Jacobian.

        ``z = (x, y, θ)`` with d_t, or ``(x, y, θ, μ1, μ2)`` without (KKT).
        Returns ``(F, J, extras)`` where extras has the local variables.
        """
        p = self.params
        pose = z[:3]
        dn, dt, geo, Phi, H, C = self._local(th1, th2, pose)
        if not self._has_dt:
            dt = (0.0, 0.0)
        grad = np.zeros(3)
        hess = np.zeros((3, 3))
        forces = []
        # local v = (dn, dt, θp) of tip i: ∂v/∂p rows, and ∇²v
        for i, (thp, sgn) in enumerate(((geo.thp1, -1.0), (geo.thp2, 1.0))):
            (g_d, g_t, g_th), (h_dd, h_dt, h_dth, h_tt, h_tth, h_thth) = \
                self._tip(dn[i], dt[i], thp)
            forces.append((g_d, g_t))
            Jv = np.array([-Phi[i], -Phi[2 + i] if self._has_dt else np.zeros(3),
                           [0.0, 0.0, sgn]])
            gv = np.array([g_d, g_t, g_th])
            Hv = np.array([[h_dd, h_dt, h_dth], [h_dt, h_tt, h_tth], [h_dth, h_tth, h_thth]])
            grad += Jv.T @ gv
            hess += Jv.T @ Hv @ Jv - g_d * H[i]
            if self._has_dt:
                hess -= g_t * H[2 + i]
        if self.effects.gravity:
            grad[1] += p.m * p.g
        extras = {"dn": dn, "dt": dt, "geo": geo, "forces": forces, "hess": hess,
                  "PhiR": Phi[2:], "C": C}
        if self._has_dt:
            return grad, hess, extras
        mu = z[3:]
        PhiR = Phi[2:]
        F = np.concatenate([grad + PhiR.T @ mu, C[2:]])
        HL = hess + mu[0] * H[2] + mu[1] * H[3]
        J = np.zeros((5, 5))
        J[:3, :3], J[:3, 3:], J[3:, :3] = HL, PhiR.T, PhiR
        extras["hess"] = HL
        return F, J, extras

    def _newton(self, th1, th2, z0):
        return self.strategy.newton(th1, th2, z0)

    def _classify(self, st):
        return self.strategy.classify(st)

    def _validity_error(self, th1, th2, st):
        """A :class:`NoEquilibrium` describing why ``st`` is outside validity, or None."""
        p = self.params
        for i, name in enumerate(("right", "left")):
            d, thp = float(st.dn[i]), float(st.theta_p[i])
            if d <= 0.0:
                return NoEquilibrium(th1, th2, "dn", f"contact lost at the {name} fingertip "
                                    f"(dn = {d:.3e} m <= 0)", name, d, 0.0)
            if d <= GRASP_MIN_DN_FRACTION * p.a:
                return NoEquilibrium(
                    th1, th2, "dn", f"the {name} fingertip only touches the object (dn = "
                    f"{d:.3e} m, not above {GRASP_MIN_DN_FRACTION:g}·a): no squeeze holds "
                    f"it; close the fingers further", name, d, GRASP_MIN_DN_FRACTION * p.a)
            if d >= p.a:
                return NoEquilibrium(th1, th2, "dn", f"{name} fingertip deformation dn = "
                                    f"{d:.4e} m reaches the radius a = {p.a} m", name, d, p.a)
            cap = float(ft.cap_edge_angle(d, thp, p.a))
            if cap >= 0.5 * math.pi:
                return NoEquilibrium(th1, th2, "cap_edge_angle",
                                    f"{name} fingertip |theta_p| + arccos(1 - dn/a) = "
                                    f"{math.degrees(cap):.2f} deg >= 90 deg (closed forms "
                                    f"invalid)", name, cap, 0.5 * math.pi)
        return None

    def _result(self, th1, th2, z, ok, it, r, st, method):
        kind, ev = self._classify(st)
        return EquilibriumResult(
            th1, th2, float(z[0]), float(z[1]), float(z[2]),
            np.array(st.dn, float), np.array(st.dt, float), np.array(st.theta_p, float),
            np.array(st.normal_force, float), np.array(st.tangential_force, float),
            kind, ev, ok, it, r, method)

    def solve(self, theta1: float, theta2: float, guess=None) -> EquilibriumResult:
        """Equilibrium for joint angles (rad), warm-started from the last answer.

        Parameters
        ----------
        theta1, theta2 : float
            Joint angles, rad.
        guess : array_like, optional
            Starting pose (x, y, θ) instead of the warm start.

        Returns
        -------
        EquilibriumResult
            Converged and valid; ``stability`` says whether it is a grasp.

        Raises
        ------
        NoEquilibrium
            Newton and the continuation both fail, the branch of minima ends
            in a fold before the target, or the stationary point is outside
            the model's validity (contact lost, cap edge ≥ 90°, dn ≥ a).
        """
        th1, th2 = float(theta1), float(theta2)
        if not (math.isfinite(th1) and math.isfinite(th2)):
            raise NoEquilibrium(th1, th2, "theta", "joint angles must be finite")
        z0 = self._last.copy()
        if guess is not None:
            z0[:3] = guess
        z, ok, it, r, ex = self._newton(th1, th2, z0)
        saddle = None
        if ok and self._validity_error(th1, th2, ex) is None:
            if self._classify(ex)[0] == "minimum":
                return self._accept(th1, th2, z, it, r, ex, "newton")
            # a stationary point that is no grasp: look for the minimum on the branch
            # from the symmetric grasp, and return this one flagged if there is none
            saddle = (z, it, r, ex)
        try:
            z, it, ex = self._continuation(th1, th2)
        except NoEquilibrium:
            if saddle is None:
                raise
            return self._accept(th1, th2, *saddle, "newton")
        r = float(np.max(np.abs(self.residual_and_jacobian(th1, th2, z)[0])))
        return self._accept(th1, th2, z, it, r, ex, "continuation")

    def _accept(self, th1, th2, z, it, r, ex, method):
        self._last = z.copy()
        return self._result(th1, th2, z, True, it, r, ex, method)

    def _continuation(self, th1, th2):
        """Follow the branch of minima from the symmetric grasp (θ̄, θ̄)."""
        tbar = 0.5 * (th1 + th2)
        z, ok, it_total, r, ex = self._newton(tbar, tbar, self._start_vector())
        if not ok:
            raise NoEquilibrium(th1, th2, "newton", f"Newton did not converge at the "
                                f"symmetric grasp ({math.degrees(tbar):.3f} deg) "
                                f"(residual {r:.3e})")
        err = self._validity_error(tbar, tbar, ex)
        if err is not None:
            raise NoEquilibrium(th1, th2, err.quantity, f"already at the symmetric grasp "
                                f"({math.degrees(tbar):.3f} deg): {err.reason}", err.fingertip,
                                err.value, err.limit)
        kind, ev = self._classify(ex)
        if kind != "minimum":
            # no branch of minima to follow: the symmetric grasp itself does not hold
            raise NoEquilibrium(
                th1, th2, "stability",
                f"the symmetric grasp ({math.degrees(tbar):.3f}, {math.degrees(tbar):.3f}) deg "
                f"is already a {kind} (Hessian eigenvalues "
                f"{np.array2string(np.asarray(ev), precision=3)}), not a grasp: the object "
                f"tips out of so light a squeeze; close the fingers further", None,
                float(np.min(ev)), 0.0)
        for k in range(1, CONTINUATION_STEPS + 1):
            s = k / CONTINUATION_STEPS
            a1, a2 = tbar + s * (th1 - tbar), tbar + s * (th2 - tbar)
            zn, ok, it, r, exn = self._newton(a1, a2, z)
            it_total += it
            err = self._validity_error(a1, a2, exn) if ok else None
            if err is not None:
                raise NoEquilibrium(th1, th2, err.quantity,
                                    f"on the way from the symmetric grasp at ({math.degrees(a1):.3f}, "
                                    f"{math.degrees(a2):.3f}) deg: {err.reason}",
                                    err.fingertip, err.value, err.limit)
            kind = self._classify(exn)[0] if ok else "none"
            if not ok or kind != "minimum":
                # report the last minimum found: the fold lies between it and (a1, a2)
                b1 = tbar + (k - 1) / CONTINUATION_STEPS * (th1 - tbar)
                b2 = tbar + (k - 1) / CONTINUATION_STEPS * (th2 - tbar)
                D = 0.5 * (b2 - b1)
                raise NoEquilibrium(
                    th1, th2, "fold",
                    f"the branch of minima from the symmetric grasp "
                    f"({math.degrees(tbar):.3f} deg) ends in a fold between (theta1, theta2) = "
                    f"({math.degrees(b1):.3f}, {math.degrees(b2):.3f}) deg (half-difference "
                    f"D = {math.degrees(D):.3f} deg, last minimum) and "
                    f"({math.degrees(a1):.3f}, {math.degrees(a2):.3f}) deg: beyond it there is "
                    f"no stable grasp ({'Newton failed' if not ok else kind})",
                    None, D, None)
            z, ex = zn, exn
        return z, it_total, ex

    def _start_vector(self):
        return np.concatenate([self.initial_pose, np.zeros(0 if self._has_dt else 2)])




class Stationary:
    """Local quantities at a Newton iterate, by name (what both strategies return).

    ``dn``, ``dt``, ``theta_p``, ``normal_force``, ``tangential_force``:
    (right, left); ``hess``: the pose Hessian of V (of the Lagrangian without
    d_t), (3, 3); ``PhiR``: pose rows of the rolling constraints, (2, 3).
    """

    __slots__ = ("dn", "dt", "theta_p", "normal_force", "tangential_force", "hess", "PhiR")

    def __init__(self, dn, dt, theta_p, normal_force, tangential_force, hess, PhiR):
        self.dn, self.dt, self.theta_p = dn, dt, theta_p
        self.normal_force, self.tangential_force = normal_force, tangential_force
        self.hess, self.PhiR = hess, PhiR


class CompiledStationary:
    """:class:`Stationary` read from the compiled strategy's output vector ``raw``
    (views by the named slices ``EX_*``, no copies: a warm solve is ~10 µs)."""

    __slots__ = ("raw",)

    def __init__(self, raw):
        self.raw = raw

    dn = property(lambda self: self.raw[EX_DN])
    dt = property(lambda self: self.raw[EX_DT])
    theta_p = property(lambda self: self.raw[EX_THETA_P])
    normal_force = property(lambda self: self.raw[EX_NORMAL])
    tangential_force = property(lambda self: self.raw[EX_TANGENTIAL])
    hess = property(lambda self: self.raw[EX_HESS].reshape(3, 3))
    PhiR = property(lambda self: self.raw[EX_PHIR].reshape(2, 3))


class ReferenceNewton:
    """Newton and classification in readable numpy, on
    :meth:`EquilibriumSolver.residual_and_jacobian`."""

    def __init__(self, solver: "EquilibriumSolver"):
        self.solver = solver
        self._has_dt = solver._has_dt

    def _eval(self, th1, th2, z):
        F, J, ex = self.solver.residual_and_jacobian(th1, th2, z)
        geo, f = ex["geo"], ex["forces"]
        st = Stationary(ex["dn"], ex["dt"], (geo.thp1, geo.thp2), (f[0][0], f[1][0]),
                        (f[0][1], f[1][1]), ex["hess"], ex["PhiR"])
        return F, J, st

    def newton(self, th1, th2, z0):
        """Damped Newton from ``z0``: (z, converged, iterations, residual, Stationary)."""
        z = np.array(z0, float)
        F, J, st = self._eval(th1, th2, z)
        r = float(np.max(np.abs(F)))
        for it in range(1, MAX_ITERATIONS + 1):
            try:
                step = np.linalg.solve(J, -F)
            except np.linalg.LinAlgError:
                return z, False, it, r, st
            if not np.all(np.isfinite(step)):
                return z, False, it, r, st
            # backtracking on the residual's norm: Newton converges to saddles too,
            # which is what we want (they are reported, not avoided)
            lam = 1.0
            while True:
                zn = z + lam * step
                try:
                    Fn, Jn, stn = self._eval(th1, th2, zn)
                    rn = float(np.max(np.abs(Fn)))
                except (ValueError, ZeroDivisionError):
                    rn = math.inf
                if rn < r or lam < 1e-4:
                    break
                lam *= 0.5
            if not math.isfinite(rn):
                return z, False, it, r, st
            z, F, J, st, r = zn, Fn, Jn, stn, rn
            if r < RESIDUAL_TOL or (lam == 1.0 and np.max(np.abs(step[:3])) < STEP_TOL):
                return z, True, it, r, st
        return z, False, MAX_ITERATIONS, r, st

    def classify(self, st):
        """(kind, eigenvalues) of the (reduced) Hessian at ``st``."""
        H = st.hess
        if self._has_dt:
            ev = np.linalg.eigvalsh(0.5 * (H + H.T))
        else:
            # tangent space of the two rolling constraints: null space of PhiR (3×1)
            _, _, vt = np.linalg.svd(st.PhiR)
            Z = vt[2:].T
            ev = np.linalg.eigvalsh(Z.T @ H @ Z)
        scale = max(np.max(np.abs(ev)), 1e-300)
        scale = max(scale, float(np.max(np.abs(H))))
        tol = NEUTRAL_RTOL * scale
        if np.all(ev > tol):
            kind = "minimum"
        elif np.all(ev < -tol):
            kind = "maximum"
        elif np.any(np.abs(ev) <= tol):
            kind = "neutral"
        else:
            kind = "saddle"
        return kind, ev



#: Layout of the compiled strategy's output vector (see
#: :mod:`soft_gripper.core.generated.fast_equilibrium`): the one place it is read.
EX_DN, EX_DT, EX_THETA_P = slice(0, 2), slice(2, 4), slice(4, 6)
EX_NORMAL, EX_TANGENTIAL = slice(6, 8), slice(8, 10)
EX_HESS, EX_PHIR, EX_EIGENVALUES, EX_KIND = slice(10, 19), slice(19, 25), slice(25, 28), 28


class CompiledNewton:
    """Newton and classification compiled with numba
    (:mod:`soft_gripper.core.generated.fast_equilibrium`): a warm solve is one call."""

    def __init__(self, solver: "EquilibriumSolver"):
        from .generated import fast_equilibrium as fe
        self.fe = fe
        self._has_dt = solver._has_dt
        self.Q = _fast_params(solver)

    def newton(self, th1, th2, z0):
        """Damped Newton from ``z0``: (z, converged, iterations, residual, Stationary)."""
        ex = np.empty(self.fe.NEX)
        z, ok, it, r = self.fe.eq_newton(th1, th2, np.asarray(z0, float), self.Q, ex)
        return z, ok, it, r, CompiledStationary(ex)

    def classify(self, st):
        """(kind, eigenvalues) of the (reduced) Hessian at ``st``."""
        ex = st.raw
        if ex[EX_KIND] < 0:
            self.fe.eq_classify(self.Q, ex)
        ev = ex[EX_EIGENVALUES]
        return KINDS[int(ex[EX_KIND])], (ev.copy() if self._has_dt else ev[:1].copy())


KINDS = ("minimum", "saddle", "maximum", "neutral")


def _fast_params(solver) -> np.ndarray:
    """``Q`` of :mod:`soft_gripper.core.generated.fast_equilibrium` for a solver."""
    p, eff = solver.params, solver.effects
    return np.array([p.L, p.d_fi, p.W_fi, p.a, 0.5 * p.W_obj, p.E, solver._sigma,
                     solver.kappa[0], solver.kappa[1], p.m * p.g if eff.gravity else 0.0,
                     1.0 if solver._has_dt else 0.0, 1.0 if solver._radial else 0.0,
                     NEUTRAL_RTOL, RESIDUAL_TOL, STEP_TOL, float(MAX_ITERATIONS)])


def solve_equilibrium(theta1: float, theta2: float, *, params: GripperParams = GripperParams(),
                      effects: Effects = Effects(), kappa=(0.0, 0.0),
                      guess=None) -> EquilibriumResult:
    """One-shot :meth:`EquilibriumSolver.solve` from the initial state."""
    return EquilibriumSolver(params, effects, kappa).solve(theta1, theta2, guess)
