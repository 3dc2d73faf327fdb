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
from the warm start does not end on a minimum, the solver continues the branch
of minima toward the target with step control (:meth:`EquilibriumSolver._follow`:
shorter steps as the smallest Hessian eigenvalue falls, rejected steps that
change branch), from the last grasp and then from the symmetric grasp (θ̄, θ̄);
where that branch ends (the saddle-node fold of docs/model.md §8, bisected to
:data:`FOLD_TOL_RAD`) it raises :class:`NoEquilibrium`, ``quantity`` ``"fold"``;
where the fingertips do not reach the object, ``"no_contact"``.

Two strategies behind one interface do Newton and the classification:
:class:`ReferenceNewton`, readable numpy code on
:meth:`EquilibriumSolver.residual_and_jacobian` (``EquilibriumSolver(fast=False)``),
and, by default when numba is installed, :class:`CompiledNewton`, the
compiled one of :mod:`.generated.fast_equilibrium` (a warm solve ~10–20 µs
instead of ~350 µs; the compiled strategy also runs the continuation's loop,
``eq_follow``, in one call, the readable one runs :meth:`EquilibriumSolver._follow`'s
Python loop).  Both return the local quantities by name
(:class:`Stationary`).  They agree to rounding (1e-12 in the
pose), with the same classification and fold behaviour; iteration counts can
differ where a far warm start backtracks (``test/core/test_equilibrium_fast.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import fingertip as ft
from .kinematics import constraints, fingertip_centres, pose_hessians
from .params import Effects, GripperParams

#: Newton stops when the residual's max-norm is below this (N and N·m).  The
#: forces are O(10–100 N) and summed from terms of that size, so rounding
#: leaves ~1e-12 N; 1e-9 is three orders above that floor.
RESIDUAL_TOL = 1e-10
#: ... or when the full Newton step is below this (m, rad): far below any
#: physical resolution, above the ~1e-16 relative rounding of a 0.1 m pose.
STEP_TOL = 1e-14
MAX_ITERATIONS = 60
#: Newton iterations of one continuation step: from the secant predictor a step converges in
#: 2–5 (Table I scene, to within 1e-7 rad of the fold); one that needs more is rejected and
#: halved, which costs less than the 60 iterations of a failing Newton beyond the fold.
CONTINUATION_MAX_ITERATIONS = 12
#: Hessian eigenvalues within this relative band of zero count as neutral.
NEUTRAL_RTOL = 1e-9
#: Longest step of the continuation along the path in joint space (rad, the larger of the
#: two joints' changes): 0.5°, the step the fixed 40-step continuation took for the 20° of
#: Table II's motion 7, where Newton from the previous minimum converges in 2–4 iterations.
CONTINUATION_MAX_STEP_RAD = math.radians(0.5)
#: An accepted step may lengthen the next one by at most this factor.
CONTINUATION_GROWTH = 2.0
#: Near a saddle-node fold the smallest Hessian eigenvalue λ falls like √(s* − s) along the
#: path, so λ² is linear in s and two accepted steps extrapolate the distance e to the fold;
#: the next step covers at most this fraction of it (the minimum and the saddle branch are
#: ~2√e apart in pose, and Newton from the previous minimum stays on the minimum's side).
FOLD_APPROACH = 0.5
#: The fold is bisected until the bracket [last minimum, first rejected step] is at most this
#: long (rad, the larger joint change along the path): ~6e-6°, far below any encoder's
#: resolution, a few hundred times above the rounding of the angles (1e-16·|θ|).
FOLD_TOL_RAD = 1e-7
#: A step is a jump to another branch when the pose moves (in (x/L, y/L, θ)) more than this
#: times the previous accepted step's move, scaled by the ratio of the steps where the step
#: grew.  Along a smooth branch the move is proportional to the step (growth ≤ 2×); on the √
#: branch near a fold, with steps of FOLD_APPROACH of the distance left, each move is ~0.7×
#: the one before (a secant prediction, by contrast, underestimates it without bound there).
JUMP_RATIO = 4.0
#: Bound on the continuation's steps (accepted and rejected): with the growth factor and the
#: bisection a path needs a few tens; hitting this is a diagnosis, not a silent stop.
MAX_CONTINUATION_STEPS = 2000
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
        The class of the refusal (stable names: a sweep classifies grasps by them):

        ``"theta"``
            a joint angle is not finite.
        ``"no_contact"``
            the fingertips do not reach the object at these angles (object upright and
            centred); ``gap`` has the gap of each fingertip (m), ``value`` the mean angle θ̄
            and ``limit`` the mean angle at which contact begins for the same half-difference
            (rad).
        ``"dn"``
            a fingertip loses contact, only touches (no squeeze), or its deformation reaches
            the radius a (``value`` dn, ``limit`` the bound, m).
        ``"cap_edge_angle"``
            |θ_p| + arccos(1 − dn/a) ≥ 90° (rad).
        ``"stability"``
            the symmetric grasp the continuation starts from is no minimum.
        ``"newton"``
            Newton does not converge at the symmetric grasp although the fingertips touch.
        ``"fold"``
            the branch of minima ends in a saddle-node fold before the target; ``bracket`` has
            the bisected fold's two ends ((θ1, θ2) of the last minimum, of the first rejected
            step; rad), ``value`` and ``limit`` their half-differences (θ2 − θ1)/2.
        ``"continuation"``
            the continuation took more than ``MAX_CONTINUATION_STEPS`` steps.
    fingertip : str or None
        ``"right"`` or ``"left"`` where it concerns one fingertip.
    value, limit : float or None
    gap : (float, float) or None
        ``"no_contact"`` only: the gaps, m, (right, left).
    bracket : ((float, float), (float, float)) or None
        ``"fold"`` only: the fold lies between these joint angles, rad.
    reason : str
        The message without the joint angles.
    """

    def __init__(
        self,
        theta1,
        theta2,
        quantity,
        message,
        fingertip=None,
        value=None,
        limit=None,
        gap=None,
        bracket=None,
    ):
        self.theta1, self.theta2 = theta1, theta2
        self.quantity, self.fingertip, self.value, self.limit = quantity, fingertip, value, limit
        self.gap, self.bracket = gap, bracket
        self.reason = message  # without the angles: for wrapping in a longer diagnosis
        super().__init__(
            f"no equilibrium at (theta1, theta2) = ({math.degrees(theta1):.4f}, "
            f"{math.degrees(theta2):.4f}) deg: {message}"
        )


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
        return {
            "theta_deg": [math.degrees(self.theta1), math.degrees(self.theta2)],
            "x_m": self.x,
            "y_m": self.y,
            "theta_obj_rad": self.theta,
            "dn_m": [float(v) for v in self.dn],
            "dt_m": [float(v) for v in self.dt],
            "theta_p_rad": [float(v) for v in self.theta_p],
            "normal_force_N": [float(v) for v in self.normal_force],
            "tangential_force_N": [float(v) for v in self.tangential_force],
            "stability": self.stability,
            "is_grasp": self.is_grasp,
            "converged": self.converged,
            "iterations": self.iterations,
            "residual": self.residual,
            "method": self.method,
        }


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
    from_last_grasp : bool
        Whether a solve whose Newton fails continues the branch from the last grasp this
        solver returned before the symmetric grasp (default; a trajectory's short path).
        False: only from the symmetric grasp, so that the answer does not depend on the
        points solved before (a sweep's class is the point's, not the path's; cheaper where
        the last grasp's branch ends, as it does across a grasp map's failing region).

    Notes
    -----
    The strategy does Newton and the classification and hands back the local
    quantities by name (:class:`Stationary`); validity, continuation and the
    result are the solver's, the same for both.
    """

    def __init__(
        self,
        params: GripperParams = GripperParams(),
        effects: Effects = Effects(),
        kappa=(0.0, 0.0),
        initial_pose=None,
        fast=None,
        from_last_grasp=True,
    ):
        self.params, self.effects = params, effects
        self.kappa = (float(kappa[0]), float(kappa[1]))
        self.initial_pose = (
            np.array([0.0, params.L, 0.0])
            if initial_pose is None
            else np.asarray(initial_pose, float)
        )
        self._has_dt = effects.has_dt
        self._radial = effects.fingertip_model == "radial"
        self._sigma = effects.sigma if self._has_dt else 0.0
        if fast is None:
            from .fast import HAVE_NUMBA

            fast = HAVE_NUMBA
        self.fast = bool(fast)
        self.from_last_grasp = bool(from_last_grasp)
        self._memo = None  # (target, continuation's answer, its refusal): _continuation_once
        self._symmetric = {}  # θ̄ -> the symmetric grasp there: _symmetric_grasp
        self.strategy = CompiledNewton(self) if self.fast else ReferenceNewton(self)
        self.reset()

    @property
    def _Q(self):
        """The compiled strategy's parameter vector (for the agreement tests)."""
        return self.strategy.Q

    def reset(self) -> None:
        """Forget the warm start (and the last grasp the continuation starts from)."""
        self._last = np.concatenate([self.initial_pose, np.zeros(0 if self._has_dt else 2)])
        self._grasp = None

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
            return (ft.radial_gradient_cs(d, E), 0.0, 0.0), (
                ft.radial_hessian_cs(d, E),
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
            )
        c, tau = math.cos(thp), math.tan(thp)
        return (
            ft.parallel_gradient_cs(d, dt, c, tau, E, self._sigma),
            ft.parallel_hessian_cs(d, dt, c, tau, E, self._sigma),
        )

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
            (g_d, g_t, g_th), (h_dd, h_dt, h_dth, h_tt, h_tth, h_thth) = self._tip(
                dn[i], dt[i], thp
            )
            forces.append((g_d, g_t))
            Jv = np.array([-Phi[i], -Phi[2 + i] if self._has_dt else np.zeros(3), [0.0, 0.0, sgn]])
            gv = np.array([g_d, g_t, g_th])
            Hv = np.array([[h_dd, h_dt, h_dth], [h_dt, h_tt, h_tth], [h_dth, h_tth, h_thth]])
            # one addend per tip in grad and hess: swapping the fingers swaps two addends,
            # which IEEE addition does exactly (the evaluation is mirror-exact)
            grad += Jv.T @ gv
            part = Jv.T @ Hv @ Jv - g_d * H[i]
            if self._has_dt:
                part -= g_t * H[2 + i]
            hess += part
        if self.effects.gravity:
            grad[1] += p.m * p.g
        extras = {
            "dn": dn,
            "dt": dt,
            "geo": geo,
            "forces": forces,
            "hess": hess,
            "PhiR": Phi[2:],
            "C": C,
        }
        if self._has_dt:
            return grad, hess, extras
        mu = z[3:]
        PhiR = Phi[2:]
        F = np.concatenate([grad + PhiR.T @ mu, C[2:]])
        HL = hess + (mu[0] * H[2] + mu[1] * H[3])
        J = np.zeros((5, 5))
        J[:3, :3], J[:3, 3:], J[3:, :3] = HL, PhiR.T, PhiR
        extras["hess"] = HL
        return F, J, extras

    def _newton(self, th1, th2, z0, max_iterations=MAX_ITERATIONS):
        return self.strategy.newton(th1, th2, z0, max_iterations)

    def _classify(self, st):
        return self.strategy.classify(st)

    def _is_valid(self, st) -> bool:
        """Whether ``st`` is inside validity (:meth:`_validity_error` is None), without
        building the diagnosis (every warm Newton of a map is checked)."""
        a, dn, thp = self.params.a, st.dn, st.theta_p
        return _inside_validity(float(dn[0]), float(thp[0]), a) and _inside_validity(
            float(dn[1]), float(thp[1]), a
        )

    def _validity_error(self, th1, th2, st):
        """A :class:`NoEquilibrium` describing why ``st`` is outside validity, or None."""
        p = self.params
        if self._is_valid(st):
            return None
        for i, name in enumerate(("right", "left")):
            d, thp = float(st.dn[i]), float(st.theta_p[i])
            if d <= 0.0:
                return NoEquilibrium(
                    th1,
                    th2,
                    "dn",
                    f"contact lost at the {name} fingertip (dn = {d:.3e} m <= 0)",
                    name,
                    d,
                    0.0,
                )
            if d <= GRASP_MIN_DN_FRACTION * p.a:
                return NoEquilibrium(
                    th1,
                    th2,
                    "dn",
                    f"the {name} fingertip only touches the object (dn = "
                    f"{d:.3e} m, not above {GRASP_MIN_DN_FRACTION:g}·a): no squeeze holds "
                    f"it; close the fingers further",
                    name,
                    d,
                    GRASP_MIN_DN_FRACTION * p.a,
                )
            if d >= p.a:
                return NoEquilibrium(
                    th1,
                    th2,
                    "dn",
                    f"{name} fingertip deformation dn = {d:.4e} m reaches the radius a = {p.a} m",
                    name,
                    d,
                    p.a,
                )
            cap = float(ft.cap_edge_angle(d, thp, p.a))
            if cap >= 0.5 * math.pi:
                return NoEquilibrium(
                    th1,
                    th2,
                    "cap_edge_angle",
                    f"{name} fingertip |theta_p| + arccos(1 - dn/a) = "
                    f"{math.degrees(cap):.2f} deg >= 90 deg (closed forms "
                    f"invalid)",
                    name,
                    cap,
                    0.5 * math.pi,
                )
        return None

    def _result(self, th1, th2, z, ok, it, r, st, method):
        kind, ev = self._classify(st)
        return EquilibriumResult(
            th1,
            th2,
            float(z[0]),
            float(z[1]),
            float(z[2]),
            np.array(st.dn, float),
            np.array(st.dt, float),
            np.array(st.theta_p, float),
            np.array(st.normal_force, float),
            np.array(st.tangential_force, float),
            kind,
            ev,
            ok,
            it,
            r,
            method,
        )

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
            The fingertips do not reach the object, Newton and the continuation
            both fail, the branch of minima ends in a (bisected) fold before the
            target, or the stationary point is outside the model's validity
            (contact lost, cap edge ≥ 90°, dn ≥ a); ``quantity`` says which.

        Notes
        -----
        Newton from the warm start first (the common case: one call).  When it
        does not end on a valid minimum, the branch of minima is continued with
        step control (:meth:`_follow`): from the last grasp this solver returned,
        if any, and, if that fails, from the symmetric grasp (θ̄, θ̄), whose
        verdict is final.  A saddle Newton found is returned (flagged) only when
        the continuation finds no minimum.
        """
        th1, th2 = _finite_angles(theta1, theta2)
        # before any Newton: where the symmetric grasp at the mean angle has no contact, the
        # target's upright play is larger still (cos D <= 1 in contact_onset_mean_angle's
        # closed form), so nothing holds; a failing Newton there costs its 60 iterations and
        # a continuation from the last grasp (a map's dearest points, half of Table I's square)
        self._refuse_without_contact(th1, th2)
        z0 = self._last.copy()
        if guess is not None:
            z0[:3] = guess
        z, ok, it, r, ex = self._newton(th1, th2, z0)
        saddle = None
        if ok and self._is_valid(ex):
            if self._classify(ex)[0] == "minimum":
                return self._accept(th1, th2, z, it, r, ex, "newton")
            # a stationary point that is no grasp: look for the minimum on the branch,
            # and return this one flagged if there is none
            saddle = (z, it, r, ex)
        try:
            z, it, ex = self._continuation_once(th1, th2)
        except NoEquilibrium:
            if saddle is None:
                raise
            return self._accept(th1, th2, *saddle, "newton")
        r = float(np.max(np.abs(self.residual_and_jacobian(th1, th2, z)[0])))
        return self._accept(th1, th2, z, it, r, ex, "continuation")

    def solve_own(self, theta1: float, theta2: float) -> EquilibriumResult:
        """The equilibrium at joint angles (rad) as a function of the angles alone.

        :meth:`solve` starts from the last answer, so where two branches of stationary
        points coexist its answer depends on the angles solved before (a map's row and
        its mirrored column reach a point along different paths).  This one never uses
        the warm start: the branch of minima is continued from the symmetric grasp
        (θ̄, θ̄) along the straight segment to the angles (docs/model.md §8); where it
        ends first (a fold, the model's validity) Newton from the initial pose runs, and
        the valid stationary point it finds is returned (a minimum off the branch, or a
        saddle, flagged), else the branch's refusal is raised.  Swapping the fingers
        mirrors every step of it, so a map is mirror symmetric exactly.

        Raises
        ------
        NoEquilibrium
            As :meth:`solve`.
        """
        th1, th2 = _finite_angles(theta1, theta2)
        self._refuse_without_contact(th1, th2)
        try:
            z, it, ex = self._continuation_from_symmetric(th1, th2)
        except NoEquilibrium:
            z, ok, it, r, ex = self._newton(th1, th2, self._start_vector())
            if ok and self._is_valid(ex):
                return self._accept(th1, th2, z, it, r, ex, "newton")
            raise
        return self._accept(
            th1, th2, z, it, self.strategy.residual(th1, th2, z), ex, "continuation"
        )

    def _continuation_from_symmetric(self, th1, th2):
        """The branch of minima from the symmetric grasp at θ̄ to (θ1, θ2)."""
        tbar = 0.5 * (th1 + th2)
        z, it_total, ex, lam, refusal = self._symmetric_grasp(tbar)
        if refusal is not None:
            raise NoEquilibrium(th1, th2, *refusal)
        z, it, ex = self._follow(
            (tbar, tbar),
            z,
            ex,
            lam,
            (th1, th2),
            f"the symmetric grasp ({math.degrees(tbar):.3f} deg)",
        )
        return z, it_total + it, ex

    def _accept(self, th1, th2, z, it, r, ex, method):
        self._last = z = z.copy()
        res = self._result(th1, th2, z, True, it, r, ex, method)
        if res.is_grasp:  # where the warm-started continuation starts next time
            self._grasp = (th1, th2, z, ex, res.hessian_eigenvalues)
        return res

    def _continuation_once(self, th1, th2):
        """:meth:`_continuation`, remembered for the last target where it depends on the
        target alone (``from_last_grasp`` false): a non-grasp solved again (after
        :meth:`reset`, from the initial pose) gets the same continuation without rerunning
        it."""
        if self.from_last_grasp:
            return self._continuation(th1, th2)
        memo = self._memo
        if memo is None or memo[0] != (th1, th2):
            try:
                memo = ((th1, th2), self._continuation(th1, th2), None)
            except NoEquilibrium as e:
                memo = ((th1, th2), None, e)
            self._memo = memo
        if memo[2] is not None:
            raise memo[2]
        return memo[1]

    def _continuation(self, th1, th2):
        """Follow the branch of minima to (θ1, θ2): (z, iterations, Stationary)."""
        tbar = 0.5 * (th1 + th2)
        if self._grasp is not None and self.from_last_grasp:
            b1, b2, zb, exb, evb = self._grasp
            try:
                return self._follow(
                    (b1, b2), zb, exb, float(np.min(evb)), (th1, th2), "the last grasp"
                )
            except NoEquilibrium:
                # the branch from the symmetric grasp decides (docs/model.md §8), unless
                # its path passes through the last grasp: then it ends where this one did
                if _on_segment((tbar, tbar), (b1, b2), (th1, th2)):
                    raise
        return self._continuation_from_symmetric(th1, th2)

    def _symmetric_grasp(self, tbar):
        """The symmetric grasp at (θ̄, θ̄), where the continuation starts: ``(z, iterations,
        Stationary, smallest eigenvalue, None)``, or ``(…, refusal)`` with the arguments
        after the angles of the :class:`NoEquilibrium` it raises (quantity, message, …).

        Newton from the initial pose at (θ̄, θ̄): a function of θ̄ alone, so it is remembered
        by θ̄ (a map's failing points share a few hundred mean angles: on the 200 × 200
        Table I map 8767 continuations start from 496); the answer is the same whether
        remembered or not, whatever was solved before.
        """
        hit = self._symmetric.get(tbar)
        if hit is not None:
            return hit
        if len(self._symmetric) >= 4096:
            self._symmetric.clear()
        z, ok, it, r, ex = self._newton(tbar, tbar, self._start_vector())
        out = None
        if not ok:
            out = (
                "newton",
                f"Newton did not converge at the "
                f"symmetric grasp ({math.degrees(tbar):.3f} deg) "
                f"(residual {r:.3e})",
            )
        else:
            err = self._validity_error(tbar, tbar, ex)
            if err is not None:
                out = (
                    err.quantity,
                    f"already at the symmetric grasp ({math.degrees(tbar):.3f} deg): {err.reason}",
                    err.fingertip,
                    err.value,
                    err.limit,
                )
            else:
                kind, ev = self._classify(ex)
                lam = float(np.min(ev))
                if kind != "minimum":
                    # no branch of minima to follow: the symmetric grasp itself does not hold
                    out = (
                        "stability",
                        f"the symmetric grasp ({math.degrees(tbar):.3f}, "
                        f"{math.degrees(tbar):.3f}) deg is already a {kind} (Hessian "
                        f"eigenvalues {np.array2string(np.asarray(ev), precision=3)}), not a "
                        f"grasp: the object tips out of so light a squeeze; close the fingers "
                        f"further",
                        None,
                        lam,
                        0.0,
                    )
        hit = self._symmetric[tbar] = (z, it, ex, None if out is not None else lam, out)
        return hit

    def _refuse_without_contact(self, th1, th2):
        """Raise ``"no_contact"`` when the symmetric grasp at θ̄ = (θ1 + θ2)/2 has no contact."""
        p = self.params
        tbar = 0.5 * (th1 + th2)
        g_sym = symmetric_gap(p, tbar)
        # at or below rounding the caps touch: the "only touches" refusal says that
        if g_sym <= GRASP_MIN_DN_FRACTION * p.a:
            return
        gap = contact_gaps(p, th1, th2)
        D = 0.5 * (th2 - th1)
        onset = contact_onset_mean_angle(p, D)
        where = (
            "never, for this half-difference (the fingertips cannot reach an upright object)"
            if onset is None
            else f"at (theta1, theta2) = ({math.degrees(onset - D):.4f}, "
            f"{math.degrees(onset + D):.4f}) deg (mean angle {math.degrees(onset):.4f} "
            f"deg, the same half-difference); close the fingers further"
        )
        raise NoEquilibrium(
            th1,
            th2,
            "no_contact",
            f"no contact at these angles: the fingertips do not reach the object (gap "
            f"{gap[0]:.4e} m right, {gap[1]:.4e} m left, object upright and centred; play "
            f"{gap[0] + gap[1]:.4e} m); contact begins {where}",
            None,
            tbar,
            onset,
            gap=gap,
        )

    def _follow(self, start, z, ex, lam, target, origin):
        """Continue the branch of minima with step control from a minimum to ``target``.

        Parameters
        ----------
        start, target : (float, float)
            Joint angles of the minimum ``z`` and of the answer wanted, rad; the path is the
            straight segment ``start + s (target − start)``, 0 ≤ s ≤ 1.
        z : ndarray, shape (3,) or (5,)
            The converged minimum at ``start``; ``ex`` its :class:`Stationary`, ``lam`` the
            smallest eigenvalue of its (reduced) Hessian.
        origin : str
            Where the branch starts, for the diagnosis.

        Returns
        -------
        (z, iterations, Stationary) at ``target``.

        Raises
        ------
        NoEquilibrium
            ``"fold"`` with the bisected bracket; a validity quantity where the branch leaves
            the valid region (bisected the same way); ``"continuation"`` past
            ``MAX_CONTINUATION_STEPS``.

        Notes
        -----
        Each step starts Newton from the secant predictor and is rejected when Newton fails
        (within :data:`CONTINUATION_MAX_ITERATIONS`), the answer is invalid or not a minimum
        (the eigenvalue changed sign), or the pose jumps (:data:`JUMP_RATIO`); a rejected
        step is halved. The step lengthens by at most
        :data:`CONTINUATION_GROWTH`, is at most :data:`CONTINUATION_MAX_STEP_RAD`, and covers
        at most :data:`FOLD_APPROACH` of the distance to the fold extrapolated from λ²
        (linear in s near a saddle-node fold); the last minimum and the first rejection
        bracket the end of the branch, bisected to :data:`FOLD_TOL_RAD`.
        """
        a0 = np.array(start, float)
        d = np.array(target, float) - a0
        span = float(np.max(np.abs(d)))
        if span == 0.0:
            return z, 0, ex
        h_max = min(1.0, CONTINUATION_MAX_STEP_RAD / span)
        h_min = 0.5 * FOLD_TOL_RAD / span
        follow = getattr(self.strategy, "follow", None)
        if follow is not None:
            # the same loop in one compiled call (a failing point's continuation is ~40
            # Newton solves: ~10 ms of Python, the dearest part of a grasp map)
            status, s, sn, why, it_total, z, ex, rejected = follow(
                a0, d, z, lam, ex, (h_max, h_min, span)
            )
            if status == 0:
                return z, it_total, ex
            if status == 1:
                an = a0 + sn * d
                if why == 2:
                    why_n = self._validity_error(an[0], an[1], rejected) or "outside validity"
                elif why == 3:
                    why_n = f"a {KINDS[int(rejected.raw[EX_KIND])]}"
                else:
                    why_n = {1: "Newton failed", 4: "a jump in pose to another branch"}[why]
                raise self._end_of_branch(target, a0 + s * d, an, why_n, origin)
            raise self._too_many_steps(target, origin, s)
        scale = np.array([1.0 / self.params.L, 1.0 / self.params.L, 1.0])
        s, h, prev = 0.0, h_max, None  # prev: (s, z) of the minimum before
        s_hi = None  # the nearest rejected step beyond s
        it_total = 0
        for _ in range(MAX_CONTINUATION_STEPS):
            sn = min(s + h, 1.0)
            an = a0 + sn * d
            guess = z if prev is None else z + (z - prev[1]) * ((sn - s) / (s - prev[0]))
            zn, ok, it, r, exn = self._newton(an[0], an[1], guess, CONTINUATION_MAX_ITERATIONS)
            it_total += it
            why_n = None
            if not ok:
                why_n = "Newton failed"
            else:
                why_n = self._validity_error(an[0], an[1], exn)
                if why_n is None:
                    kind, ev = self._classify(exn)
                    if kind != "minimum":
                        why_n = f"a {kind}"
                    elif prev is not None:
                        moved = np.max(np.abs((zn[:3] - z[:3]) * scale))
                        before = np.max(np.abs((z[:3] - prev[1][:3]) * scale))
                        grew = max(1.0, (sn - s) / (s - prev[0]))
                        if moved > JUMP_RATIO * max(before * grew, 1e-9):
                            why_n = "a jump in pose to another branch"
            if why_n is None:
                lam_n = float(np.min(ev))
                h_next = min(h_max, CONTINUATION_GROWTH * (sn - s))
                if lam_n < lam:
                    # λ² ≈ c (s* − s) near the fold: the distance left to it
                    e = lam_n**2 * (sn - s) / (lam**2 - lam_n**2)
                    h_next = min(h_next, max(FOLD_APPROACH * e, h_min))
                prev = (s, z)
                s, z, ex, lam = sn, zn, exn, lam_n
                if s >= 1.0:
                    return z, it_total, ex
                h = max(h_next, h_min)
                if s_hi is not None:
                    if s >= s_hi:
                        s_hi = None
                    elif (s_hi - s) * span <= FOLD_TOL_RAD:
                        # the rejection came from a start farther away: it counts only
                        # when repeated from this minimum, within the tolerance
                        h = s_hi - s
                    else:
                        h = min(h, 0.5 * (s_hi - s))  # bisect the bracket
            else:
                if (sn - s) * span <= FOLD_TOL_RAD:
                    raise self._end_of_branch(target, a0 + s * d, an, why_n, origin)
                s_hi = sn
                h = 0.5 * (s_hi - s)
        raise self._too_many_steps(target, origin, s)

    @staticmethod
    def _too_many_steps(target, origin, s):
        return NoEquilibrium(
            *target,
            "continuation",
            f"the continuation from {origin} took "
            f"more than {MAX_CONTINUATION_STEPS} steps (last minimum at s = "
            f"{s:.6g} of the path); report this with the scene",
        )

    @staticmethod
    def _end_of_branch(target, lo, hi, why, origin):
        """The :class:`NoEquilibrium` where the branch ends between ``lo`` and ``hi``."""
        where = f"({math.degrees(lo[0]):.6f}, {math.degrees(lo[1]):.6f}) deg"
        if isinstance(why, NoEquilibrium):  # the branch leaves the valid region
            return NoEquilibrium(
                *target,
                why.quantity,
                f"on the way from {origin}, after the last valid minimum at {where}: {why.reason}",
                why.fingertip,
                why.value,
                why.limit,
            )
        D_lo, D_hi = 0.5 * (lo[1] - lo[0]), 0.5 * (hi[1] - hi[0])
        return NoEquilibrium(
            *target,
            "fold",
            f"the branch of minima from {origin} ends in a fold between (theta1, theta2) = "
            f"{where} (half-difference D = {math.degrees(D_lo):.6f} deg, last minimum) and "
            f"({math.degrees(hi[0]):.6f}, {math.degrees(hi[1]):.6f}) deg (D = "
            f"{math.degrees(D_hi):.6f} deg, {why}; bisected to {FOLD_TOL_RAD:g} rad): beyond "
            f"it there is no stable grasp",
            None,
            D_lo,
            D_hi,
            bracket=((float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1]))),
        )

    def _start_vector(self):
        return np.concatenate([self.initial_pose, np.zeros(0 if self._has_dt else 2)])


def _finite_angles(theta1, theta2) -> tuple:
    """The joint angles as floats; ``NoEquilibrium("theta")`` unless both are finite."""
    th1, th2 = float(theta1), float(theta2)
    if not (math.isfinite(th1) and math.isfinite(th2)):
        raise NoEquilibrium(th1, th2, "theta", "joint angles must be finite")
    return th1, th2


def _inside_validity(d: float, thp: float, a: float) -> bool:
    """Whether one fingertip passes every check of :meth:`EquilibriumSolver._validity_error`
    (the same comparisons on the same floats, the scalar path of
    :func:`~soft_gripper.core.fingertip.cap_edge_angle`)."""
    if d <= 0.0 or d <= GRASP_MIN_DN_FRACTION * a or d >= a:
        return False
    return ft.cap_edge_angle(d, thp, a) < 0.5 * math.pi


def _on_segment(a, b, c) -> bool:
    """Whether the point ``b`` lies on the segment from ``a`` to ``c`` (to rounding)."""
    u, v = (b[0] - a[0], b[1] - a[1]), (c[0] - a[0], c[1] - a[1])
    vv = v[0] * v[0] + v[1] * v[1]
    t = (u[0] * v[0] + u[1] * v[1]) / vv if vv > 0.0 else -1.0
    return 0.0 <= t <= 1.0 and abs(u[0] * v[1] - u[1] * v[0]) <= 1e-12 * vv


def contact_gaps(p: GripperParams, theta1: float, theta2: float):
    """Gap between each undeformed fingertip and the upright, centred object (m).

    With the object at x = 0, θ = 0 (where the symmetric grasp holds it, by symmetry)
    fingertip i's gap is its centre's distance from the object's face minus a:
    ``O1x − a − W_obj/2`` and ``−O2x − a − W_obj/2``; it is −dn of (M3). Negative: overlap.

    Returns
    -------
    (float, float)
        Right, left; m.
    """
    o1x, _, o2x, _ = fingertip_centres(p, theta1, theta2)
    base = p.a + 0.5 * p.W_obj
    return float(o1x - base), float(-o2x - base)


def symmetric_gap(p: GripperParams, tbar: float) -> float:
    """:func:`contact_gaps` at (θ̄, θ̄), either fingertip's, in scalar closed form (m).

    ``W_fi − L sin θ̄ − d_fi cos θ̄ − a − W_obj/2`` (O1x of (M1) minus the face): the
    check every :meth:`EquilibriumSolver.solve` makes first, ~0.6 µs instead of ~12 µs
    through the array code (equal to it to rounding, ``test_equilibrium.py``).
    """
    return p.W_fi - p.L * math.sin(tbar) - p.d_fi * math.cos(tbar) - p.a - 0.5 * p.W_obj


def contact_onset_mean_angle(p: GripperParams, D: float):
    """Mean angle θ̄ at which the fingertips at (θ̄ − D, θ̄ + D) first reach the object (rad).

    The play between the fingertips and an upright object, the sum of the two
    :func:`contact_gaps`, is ``2 W_fi − 2 cos D (L sin θ̄ + d_fi cos θ̄) − 2a − W_obj``; it
    vanishes at ``sin(θ̄ + φ) = (W_fi − a − W_obj/2) / (ρ cos D)`` with
    ``ρ = √(L² + d_fi²)``, ``φ = atan2(d_fi, L)`` (the smaller root: the fingers close inward).
    None when that has no solution (|D| too large for the fingertips to reach the object).
    """
    rho, phi = math.hypot(p.L, p.d_fi), math.atan2(p.d_fi, p.L)
    c = math.cos(D)
    if c <= 0.0:
        return None
    arg = (p.W_fi - p.a - 0.5 * p.W_obj) / (rho * c)
    if abs(arg) > 1.0:
        return None
    return math.asin(arg) - phi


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
        st = Stationary(
            ex["dn"],
            ex["dt"],
            (geo.thp1, geo.thp2),
            (f[0][0], f[1][0]),
            (f[0][1], f[1][1]),
            ex["hess"],
            ex["PhiR"],
        )
        return F, J, st

    def newton(self, th1, th2, z0, max_iterations=MAX_ITERATIONS):
        """Damped Newton from ``z0``: (z, converged, iterations, residual, Stationary)."""
        z = np.array(z0, float)
        F, J, st = self._eval(th1, th2, z)
        r = float(np.max(np.abs(F)))
        for it in range(1, max_iterations + 1):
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
        return z, False, max_iterations, r, st

    def residual(self, th1, th2, z) -> float:
        """max|F(z)|."""
        return float(np.max(np.abs(self.solver.residual_and_jacobian(th1, th2, z)[0])))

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
#: Index of Newton's iteration cap in the parameter vector ``Q`` (:func:`_fast_params`).
Q_MAX_ITERATIONS = 15


class CompiledNewton:
    """Newton and classification compiled with numba
    (:mod:`soft_gripper.core.generated.fast_equilibrium`): a warm solve is one call."""

    def __init__(self, solver: "EquilibriumSolver"):
        from .generated import fast_equilibrium as fe

        self.fe = fe
        self._has_dt = solver._has_dt
        self.Q = _fast_params(solver)
        self.L = solver.params.L
        # the same parameters with the continuation's iteration cap
        self._Q_by_cap = {MAX_ITERATIONS: self.Q}

    def _cap(self, max_iterations):
        """``Q`` with Newton's iteration cap ``max_iterations``."""
        Q = self._Q_by_cap.get(max_iterations)
        if Q is None:
            Q = self._Q_by_cap[max_iterations] = self.Q.copy()
            Q[Q_MAX_ITERATIONS] = float(max_iterations)
        return Q

    def newton(self, th1, th2, z0, max_iterations=MAX_ITERATIONS):
        """Damped Newton from ``z0``: (z, converged, iterations, residual, Stationary)."""
        ex = np.empty(self.fe.NEX)
        z, ok, it, r = self.fe.eq_newton(
            th1, th2, np.asarray(z0, float), self._cap(max_iterations), ex
        )
        return z, ok, it, r, CompiledStationary(ex)

    def residual(self, th1, th2, z) -> float:
        """max|F(z)| (``eq_eval``)."""
        n = len(z)
        return float(
            self.fe.eq_eval(
                th1,
                th2,
                np.asarray(z, float),
                self.Q,
                np.empty(n),
                np.empty((n, n)),
                np.empty(self.fe.NEX),
            )
        )

    def follow(self, a0, d, z, lam, st, steps):
        """:meth:`EquilibriumSolver._follow`'s loop in one call (``eq_follow``).

        ``steps`` = (h_max, h_min, span) of the path.  Returns ``(status, s, sn, why,
        iterations, z, Stationary at s, Stationary of the rejected step)``; the codes are
        ``eq_follow``'s.
        """
        h_max, h_min, span = steps
        P = np.array(
            [
                1.0 / self.L,
                h_max,
                h_min,
                span,
                FOLD_TOL_RAD,
                CONTINUATION_GROWTH,
                FOLD_APPROACH,
                JUMP_RATIO,
                float(MAX_CONTINUATION_STEPS),
                GRASP_MIN_DN_FRACTION,
            ]
        )
        z = np.array(z, float)
        ex = np.array(st.raw, float)
        rejected = np.empty(self.fe.NEX)
        status, s, sn, why, it = self.fe.eq_follow(
            a0, d, z, float(lam), self.Q, self._cap(CONTINUATION_MAX_ITERATIONS), P, ex, rejected
        )
        return (
            int(status),
            s,
            sn,
            int(why),
            int(it),
            z,
            CompiledStationary(ex),
            CompiledStationary(rejected),
        )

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
    return np.array(
        [
            p.L,
            p.d_fi,
            p.W_fi,
            p.a,
            0.5 * p.W_obj,
            p.E,
            solver._sigma,
            solver.kappa[0],
            solver.kappa[1],
            p.m * p.g if eff.gravity else 0.0,
            1.0 if solver._has_dt else 0.0,
            1.0 if solver._radial else 0.0,
            NEUTRAL_RTOL,
            RESIDUAL_TOL,
            STEP_TOL,
            float(MAX_ITERATIONS),
        ]
    )


def solve_equilibrium(
    theta1: float,
    theta2: float,
    *,
    params: GripperParams = GripperParams(),
    effects: Effects = Effects(),
    kappa=(0.0, 0.0),
    guess=None,
) -> EquilibriumResult:
    """One-shot :meth:`EquilibriumSolver.solve` from the initial state."""
    return EquilibriumSolver(params, effects, kappa).solve(theta1, theta2, guess)
