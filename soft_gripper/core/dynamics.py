"""Constrained Lagrangian dynamics of the pinch, for a chosen set of effects.

Equations (docs/model.md M11–M13)::

    M q̈ = f + Phiᵀ lam,     f = −∂U/∂q − ∂D/∂q̇ + Q
    Phi q̈ = −(Phi_dot q̇ + stabilisation)                    (M12)

i.e. the augmented system ``[M −Phiᵀ; −Phi 0] [q̈; lam] = [f; Phi_dot q̇ + s]``,
which :func:`augmented_system` writes once.  The hot path
:meth:`PinchSystem.evaluate` exploits the structure of (M13): the columns of
Phi for the massless deformation coordinates are the identity, so those rows
give ``lam = −f_d`` directly and the rest is a diagonal solve (plus a 2×2 one
when no d_t exists, where the rolling constraints act on massive coordinates).
Both are tested to agree.

State layout ``y = [q, q̇, z]`` where ``q`` holds only the coordinates the
effects call for, in the order of :data:`kinematics.COORDINATE_NAMES`:

* ``x, y, theta`` always;
* ``theta1, theta2`` only with ``finger_dynamics`` (otherwise prescribed);
* ``dn1, dn2`` always;
* ``dt1, dt2`` only with tangential deformation in the parallel model;
* ``z`` (the two PID integrals, rad·s) only with ``controller: pid``.

So the state has 2·nq + nz entries: 20 for the full model, 10 with
prescribed fingers and no tangential deformation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from . import fingertip as ft
from . import kinematics
from .joint_friction import joint_friction
from .kinematics import (
    COORDINATE_NAMES,
    DN1,
    DN2,
    DT1,
    DT2,
    TH,
    TH1,
    TH2,
    Geometry,
    X,
    Y,
    constraint_values,
    constraints,
    jacobian_rows,
)
from .params import Effects, GripperParams, PidGains
from .pid import integral_rate, pid_law

JointMotion = Callable[[float], tuple]
"""``t -> (th1, th2, w1, w2, acc1, acc2)``: prescribed joint motion (rad, rad/s, rad/s²)."""


@dataclass
class Inputs:
    """Inputs held constant by the caller over a step (zero-order hold).

    Attributes
    ----------
    theta_d : ndarray, shape (2,)
        PID set-point, rad (used with ``controller: pid``).
    torque : ndarray, shape (2,)
        Joint torques, N·m (used with ``controller: none`` and finger dynamics).
    force : ndarray, shape (2,)
        External force on the object (F_x, F_y), N (``external_force``).
    force_point : ndarray, shape (2,)
        Its point of application in the object frame, m.
    joint_motion : callable or None
        Prescribed joint motion (without ``finger_dynamics``).
    """

    theta_d: np.ndarray = field(default_factory=lambda: np.zeros(2))
    torque: np.ndarray = field(default_factory=lambda: np.zeros(2))
    force: np.ndarray = field(default_factory=lambda: np.zeros(2))
    force_point: np.ndarray = field(default_factory=lambda: np.zeros(2))
    joint_motion: Optional[JointMotion] = None


@dataclass
class Evaluation:
    """One evaluation of the dynamics (all SI).

    ``ydot`` (ny,), ``lam`` (4,) = [λ1H, λ2H, λ1N, λ2N] (normal forces and
    tangential contact forces, N), ``C`` (4,) constraint values (m),
    ``Cdot`` (4,) their rates (m/s), ``u`` (2,) joint torques applied by the
    actuators (N·m; the joint friction of M10′ acts besides them),
    ``q``/``qd``/``qdd`` full 9-vectors.
    """

    ydot: np.ndarray
    lam: np.ndarray
    C: np.ndarray
    Cdot: np.ndarray
    u: np.ndarray
    q: list
    qd: list
    qdd: np.ndarray


@dataclass
class BatchEvaluation:
    """:meth:`PinchSystem.evaluate_batch` of N states (all SI).

    ``q``, ``qd`` (N, 9) full coordinates and velocities, ``u`` (N, 2) joint
    torques, ``lam`` (N, 4) multipliers, ``C`` (N, 4) constraint values,
    ``T``, ``U`` (N,) kinetic and potential energy.
    """

    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    lam: np.ndarray
    C: np.ndarray
    T: np.ndarray
    U: np.ndarray


def _trig(angle):
    """(cos, tan) of ``math`` for a float (the inner loop), of numpy for arrays."""
    return (math.cos, math.tan) if isinstance(angle, float) else (np.cos, np.tan)


def augmented_system(M_diag, Phi, f, b):
    """The augmented matrix and right-hand side of (M13), written once.

    Parameters
    ----------
    M_diag : ndarray, shape (n,)
        Diagonal mass matrix (zeros for the massless coordinates).
    Phi : ndarray, shape (m, n)
    f : ndarray, shape (n,)
    b : ndarray, shape (m,)
        ``Phi_dot q̇ + stabilisation`` so that ``−Phi q̈ = b``.

    Returns
    -------
    A : ndarray, shape (n + m, n + m)
        ``[M −Phiᵀ; −Phi 0]``.
    r : ndarray, shape (n + m,)
        ``[f; b]``; the solution is ``[q̈; lam]``.
    """
    n, m = Phi.shape[1], Phi.shape[0]
    A = np.zeros((n + m, n + m))
    A[:n, :n] = np.diag(M_diag)
    A[:n, n:] = -Phi.T
    A[n:, :n] = -Phi
    return A, np.concatenate([f, b])


class PinchSystem:
    """The pinch of docs/model.md as an ODE ``ẏ = F(t, y; inputs)`` for given effects.

    Parameters
    ----------
    params : GripperParams
    effects : Effects
    gains : PidGains
        Used when ``effects.controller == "pid"``.
    kappa : (float, float)
        Contact constants of (M4′), m (docs/model.md §6).
    solver : {"structured", "augmented"}
        How the linear system of (M13) is solved: by its structure (fast,
        default) or by a dense solve of :func:`augmented_system` (reference).
    """

    def __init__(
        self,
        params: GripperParams = GripperParams(),
        effects: Effects = Effects(),
        gains: PidGains = PidGains(),
        kappa=(0.0, 0.0),
        solver: str = "structured",
    ):
        if solver not in ("structured", "augmented"):
            raise ValueError(f"solver = {solver!r}: must be 'structured' or 'augmented'")
        self.params, self.effects, self.gains = params, effects, gains
        self.kappa = (float(kappa[0]), float(kappa[1]))
        self.solver = solver
        full = [X, Y, TH]
        if effects.finger_dynamics:
            full += [TH1, TH2]
        full += [DN1, DN2]
        if effects.has_dt:
            full += [DT1, DT2]
        self.coords = tuple(full)  # full index of each state coordinate
        self.coordinate_names = tuple(COORDINATE_NAMES[i] for i in full)
        self.nq = len(full)
        self.nz = 2 if effects.controller == "pid" else 0
        self.ny = 2 * self.nq + self.nz
        p = params
        mass_full = np.array([p.m, p.m, p.I_obj, p.I_f, p.I_f, 0, 0, 0, 0], float)
        self.M_diag = mass_full[list(full)]
        self._massive = [i for i in full if mass_full[i] > 0]
        self._massive_pos = [full.index(i) for i in self._massive]
        self._inv_mass = 1.0 / mass_full[self._massive]
        self._dn_pos = [full.index(DN1), full.index(DN2)]
        self._dt_pos = [full.index(DT1), full.index(DT2)] if effects.has_dt else []
        self._sigma = effects.sigma
        self._position_rolling = effects.rolling_stabilisation == "position"

    # ------------------------------------------------------------------ state
    def index(self, name: str) -> int:
        """Position of coordinate ``name`` in ``q`` (raises KeyError if absent)."""
        try:
            return self.coordinate_names.index(name)
        except ValueError:
            raise KeyError(
                f"coordinate {name!r} is not in this system (effects leave {self.coordinate_names})"
            ) from None

    def state_from_full(self, q9, qd9=None, z=None) -> np.ndarray:
        """Pack full 9-vectors (and PID integrals) into a state ``y`` (ny,)."""
        q9 = np.asarray(q9, float)
        qd9 = np.zeros(9) if qd9 is None else np.asarray(qd9, float)
        y = np.zeros(self.ny)
        y[: self.nq] = q9[list(self.coords)]
        y[self.nq : 2 * self.nq] = qd9[list(self.coords)]
        if self.nz:
            y[2 * self.nq :] = np.zeros(2) if z is None else z
        return y

    def full(self, t: float, y, inputs: Inputs):
        """Full coordinates, velocities and prescribed joint accelerations.

        Returns
        -------
        q, qd : list of 9 floats
        acc : (float, float) or None
            θ̈ of prescribed joints (None when the fingers are dynamic).
        """
        q = [0.0] * 9
        qd = [0.0] * 9
        nq = self.nq
        for k, i in enumerate(self.coords):
            q[i] = float(y[k])
            qd[i] = float(y[nq + k])
        acc = None
        if not self.effects.finger_dynamics:
            if inputs.joint_motion is None:
                raise ValueError(
                    "prescribed fingers (finger_dynamics: false) need inputs.joint_motion"
                )
            th1, th2, w1, w2, a1, a2 = inputs.joint_motion(t)
            q[TH1], q[TH2], qd[TH1], qd[TH2] = th1, th2, w1, w2
            acc = (a1, a2)
        return q, qd, acc

    # ------------------------------------------------------------------ terms
    def tip_gradients(self, q, geo: Geometry):
        """(∂U/∂dn, ∂U/∂dt, ∂U/∂θp) of each fingertip: two 3-tuples.

        ``q`` holds floats (one state) or arrays (a batch, :meth:`evaluate_batch`).
        """
        E = self.params.E
        if self.effects.fingertip_model == "radial":
            return (
                (ft.radial_gradient_cs(q[DN1], E), 0.0, 0.0),
                (ft.radial_gradient_cs(q[DN2], E), 0.0, 0.0),
            )
        sig = self._sigma if self.effects.has_dt else 0.0
        out = []
        for dn, dt, thp in ((q[DN1], q[DT1], geo.thp1), (q[DN2], q[DT2], geo.thp2)):
            cos, tan = _trig(thp)
            out.append(ft.parallel_gradient_cs(dn, dt, cos(thp), tan(thp), E, sig))
        return tuple(out)

    def potential(self, q):
        """U of (M7) at full coordinates ``q`` (J); floats or a batch of arrays."""
        p, E = self.params, self.params.E
        thp = (q[TH1] - q[TH], q[TH2] + q[TH])
        dn = (q[DN1], q[DN2])
        dt = (q[DT1], q[DT2]) if self.effects.has_dt else (0.0, 0.0)
        U = 0.0
        for i in range(2):
            if self.effects.fingertip_model == "radial":
                U += ft.radial_energy_cs(dn[i], E)
            else:
                cos, tan = _trig(thp[i])
                U += ft.parallel_energy_cs(dn[i], dt[i], cos(thp[i]), tan(thp[i]), E, self._sigma)
        if self.effects.gravity:
            U += p.m * p.g * q[Y]
        return U

    def kinetic(self, qd) -> float:
        """T of (M8) from full velocities (J)."""
        p = self.params
        return 0.5 * (
            p.m * (qd[X] ** 2 + qd[Y] ** 2)
            + p.I_obj * qd[TH] ** 2
            + p.I_f * (qd[TH1] ** 2 + qd[TH2] ** 2)
        )

    def torques(self, y, q, qd, inputs: Inputs):
        """Joint torques (u1, u2) and the PID integral rates (2,) or None."""
        if self.effects.controller == "pid":
            z = y[2 * self.nq :]
            u, zd = [0.0, 0.0], [0.0, 0.0]
            for i, (j, g) in enumerate(((TH1, self.gains), (TH2, self.gains))):
                e = q[j] - float(inputs.theta_d[i])
                u[i], u_unsat = pid_law(g, e, qd[j], float(z[i]))
                zd[i] = integral_rate(g, e, float(z[i]), u_unsat)
            return u, zd
        if self.effects.finger_dynamics:
            return [float(inputs.torque[0]), float(inputs.torque[1])], None
        return [0.0, 0.0], None

    def generalized_forces(self, q, qd, geo: Geometry, u, inputs: Inputs):
        """``f = −∂U/∂q − ∂D/∂q̇ + Q`` of (M11), full (9,) or (9, N) for a batch.

        ``Q`` holds the joint torques ``u`` and, with finger dynamics, the joint
        friction of (M10′) (:mod:`~soft_gripper.core.joint_friction`).

        Written once for :meth:`evaluate` (floats: one state, the integrators'
        inner loop) and :meth:`evaluate_batch` (arrays of N states: the sample
        table); ``u`` is the pair of joint torques (floats or (N,) arrays).
        """
        p, eff = self.params, self.effects
        (u1d, u1t, u1th), (u2d, u2t, u2th) = self.tip_gradients(q, geo)
        f = np.zeros((9,) + np.shape(q[X]))
        f[TH] = u1th - u2th  # θp1 = θ1 − θ, θp2 = θ2 + θ
        f[TH1] = -u1th + u[0]
        f[TH2] = -u2th + u[1]
        f[DN1], f[DN2] = -u1d, -u2d
        f[DT1], f[DT2] = -u1t, -u2t
        if eff.gravity:
            f[Y] = -p.m * p.g
        if eff.finger_dynamics and p.has_joint_friction:
            # (M10′): friction on the dynamic joints; a prescribed joint's motion is given
            # (its friction changes only the torque that drives it, not the pinch)
            f[TH1] += joint_friction(p.b_joint, p.tau_c, p.v_eps, qd[TH1])[0]
            f[TH2] += joint_friction(p.b_joint, p.tau_c, p.v_eps, qd[TH2])[0]
        if eff.viscosity:
            f[DN1] -= p.c_n * qd[DN1]
            f[DN2] -= p.c_n * qd[DN2]
            if eff.has_dt:
                f[DT1] -= p.c_t * qd[DT1]
                f[DT2] -= p.c_t * qd[DT2]
        if eff.external_force:
            fx, fy = float(inputs.force[0]), float(inputs.force[1])
            rx, ry = float(inputs.force_point[0]), float(inputs.force_point[1])
            c, s = geo.c, geo.s
            f[X] += fx
            f[Y] += fy
            f[TH] += (c * rx - s * ry) * fy - (s * rx + c * ry) * fx
        return f

    # ------------------------------------------------------------------ solve
    def evaluate(self, t: float, y, inputs: Inputs) -> Evaluation:
        """Accelerations, multipliers and constraint values at (t, y)."""
        p = self.params
        q, qd, acc = self.full(t, y, inputs)
        C, Phi, gamma, geo = constraints(p, q, qd, self.kappa)
        u, zd = self.torques(y, q, qd, inputs)

        f = self.generalized_forces(q, qd, geo, u, inputs)

        Cdot = Phi @ np.asarray(qd)
        b = np.asarray(gamma)
        al = p.alpha
        b[:2] += 2.0 * al * Cdot[:2] + al * al * np.asarray(C[:2])
        if self._position_rolling:
            b[2:] += 2.0 * al * Cdot[2:] + al * al * np.asarray(C[2:])
        else:
            b[2:] += p.beta * Cdot[2:]
        if acc is not None:  # prescribed joints: their known θ̈ moves to the right
            b += Phi[:, TH1] * acc[0] + Phi[:, TH2] * acc[1]

        cols = list(self.coords)
        if self.solver == "augmented":
            A, r = augmented_system(self.M_diag, Phi[:, cols], f[cols], b)
            sol = np.linalg.solve(A, r)
            qdd_free, lam = sol[: self.nq], sol[self.nq :]
        else:
            qdd_free, lam = self._structured_solve(Phi, f, b)

        ydot = np.empty(self.ny)
        ydot[: self.nq] = y[self.nq : 2 * self.nq]
        ydot[self.nq : 2 * self.nq] = qdd_free
        if self.nz:
            ydot[2 * self.nq :] = zd
        qdd = np.zeros(9)
        qdd[cols] = qdd_free
        if acc is not None:
            qdd[TH1], qdd[TH2] = acc
        return Evaluation(ydot, lam, np.asarray(C), Cdot, np.asarray(u), q, qd, qdd)

    def _structured_solve(self, Phi, f, b):
        """Solve (M13) by its structure: massless rows first, then diagonal M."""
        mas = self._massive
        lam = np.empty(4)
        lam[0], lam[1] = -f[DN1], -f[DN2]
        Pm = Phi[:, mas]  # (4, n_massive)
        if self.effects.has_dt:
            lam[2], lam[3] = -f[DT1], -f[DT2]
            qdd_m = (f[mas] + Pm.T @ lam) * self._inv_mass
        else:
            # rolling rows act on massive coordinates only: a 2×2 Schur complement
            PN = Pm[2:]
            base = (f[mas] + Pm[:2].T @ lam[:2]) * self._inv_mass
            S = (PN * self._inv_mass) @ PN.T
            lam[2:] = np.linalg.solve(S, -b[2:] - PN @ base)
            qdd_m = base + (PN.T @ lam[2:]) * self._inv_mass
        qdd = np.empty(self.nq)
        qdd[self._massive_pos] = qdd_m
        # −Phi q̈ = b with the identity columns of the massless coordinates
        qdd[self._dn_pos] = -b[:2] - Pm[:2] @ qdd_m
        if self._dt_pos:
            qdd[self._dt_pos] = -b[2:] - Pm[2:] @ qdd_m
        return qdd, lam

    def evaluate_batch(self, ts, Ys, inputs: Inputs, u, qdd=None) -> BatchEvaluation:
        """The quantities of :meth:`evaluate` for N states at once (the sample table).

        The same generalized forces (:meth:`generalized_forces`) and the same
        massless rows of (M13) (``λH = −f_dn``, with d_t ``λN = −f_dt``) as
        :meth:`evaluate`; without d_t the rolling multipliers act on massive
        coordinates and are recovered from the accelerations ``qdd`` by the
        normal equations of ``Φ_Nᵀ λ_N = M q̈ − f − Φ_Hᵀ λ_H`` (consistent).

        Parameters
        ----------
        ts : ndarray, shape (N,)
        Ys : ndarray, shape (N, ny)
        inputs : Inputs
            Held over the batch, except a prescribed joint motion, evaluated at each ``ts``.
        u : ndarray, shape (N, 2)
            Joint torques at each state (the compiled PID law, or the held torque).
        qdd : ndarray, shape (N, nq), optional
            Accelerations of the state's coordinates; needed without d_t only.
        """
        p, eff = self.params, self.effects
        Ys = np.asarray(Ys, float)
        N, nq = Ys.shape[0], self.nq
        cols = list(self.coords)
        q = np.zeros((9, N))
        qd = np.zeros((9, N))
        q[cols] = Ys[:, :nq].T
        qd[cols] = Ys[:, nq : 2 * nq].T
        if not eff.finger_dynamics:
            J = np.array([inputs.joint_motion(float(t)) for t in ts], float).reshape(N, 6)
            q[TH1], q[TH2], qd[TH1], qd[TH2] = J[:, 0], J[:, 1], J[:, 2], J[:, 3]
        geo = Geometry(p, *(q[i] for i in (X, Y, TH, TH1, TH2)))
        C = np.stack(constraint_values(p, geo, q[DN1], q[DN2], q[DT1], q[DT2], self.kappa), 1)
        u = np.asarray(u, float)
        f = self.generalized_forces(q, qd, geo, (u[:, 0], u[:, 1]), inputs)
        lam = np.empty((N, 4))
        lam[:, 0], lam[:, 1] = -f[DN1], -f[DN2]
        if eff.has_dt:
            lam[:, 2], lam[:, 3] = -f[DT1], -f[DT2]
        else:
            if qdd is None:
                raise ValueError("evaluate_batch without d_t needs the accelerations qdd")
            mas = self._massive
            qdd9 = np.zeros((9, N))
            qdd9[cols] = np.asarray(qdd, float).T
            # the massive columns of Phi's rows (kinematics.jacobian_rows), (N, n_massive)
            PH1, PH2, PN1, PN2 = (np.zeros((N, len(mas))) for _ in range(4))
            for P, row in zip((PH1, PH2, PN1, PN2), jacobian_rows(p, geo)):
                for j, v in row:
                    if j in mas:
                        P[:, mas.index(j)] = v
            Mm = self.M_diag[self._massive_pos]
            r = Mm * qdd9[mas].T - f[mas].T - PH1 * lam[:, :1] - PH2 * lam[:, 1:2]
            A11 = np.einsum("ij,ij->i", PN1, PN1)
            A12 = np.einsum("ij,ij->i", PN1, PN2)
            A22 = np.einsum("ij,ij->i", PN2, PN2)
            b1 = np.einsum("ij,ij->i", PN1, r)
            b2 = np.einsum("ij,ij->i", PN2, r)
            det = A11 * A22 - A12 * A12
            lam[:, 2] = (A22 * b1 - A12 * b2) / det
            lam[:, 3] = (A11 * b2 - A12 * b1) / det
        return BatchEvaluation(q.T, qd.T, u, lam, C, self.kinetic(qd), self.potential(q))

    def rhs(self, t: float, y, inputs: Inputs) -> np.ndarray:
        """ẏ (ny,) — the function the integrators call."""
        return self.evaluate(t, y, inputs).ydot

    def jacobian(self, t: float, y, inputs: Inputs, compiled: Optional[bool] = None) -> np.ndarray:
        """∂ẏ/∂y (ny, ny), analytic, for every effect combination.

        The Jacobian is the exact derivative of this right-hand side (PID
        saturation and the ``max(d, 0)`` of first contact differentiated
        piecewise).  It is straight-line code generated with sympy from
        docs/model.md by ``tools/gen_dynamics.py`` rather than derived by hand:
        through Phi, its derivative, the fingertip Hessians and (without d_t)
        a 2×2 Schur complement, the hand-derived chain rule would be several
        hundred terms per effect combination, each a chance for an error
        that a finite-difference test sees only as a tolerance miss.  The
        generated model differentiates the constraints itself, so
        ``test/core/test_jacobian.py`` checking its right-hand side against
        :meth:`rhs` also cross-checks :mod:`kinematics`.

        Parameters
        ----------
        compiled : bool, optional
            Use the numba-compiled kernels (:mod:`soft_gripper.core.fast`);
            default: when numba is installed.  False runs the same code in
            plain Python (~1 ms).
        """
        from . import fast

        if compiled is None:
            compiled = fast.HAVE_NUMBA
        if compiled:
            return fast.fast_for(self).jacobian(t, y, inputs)
        return fast.python_jacobian(self, t, y, inputs)

    def energy(self, t: float, y, inputs: Inputs) -> tuple[float, float]:
        """(T, U) at (t, y), J."""
        q, qd, _ = self.full(t, y, inputs)
        return self.kinetic(qd), self.potential(q)

    def contact_wrenches(self, ev: Evaluation):
        """Force (N) and torque about G (N·m) that each fingertip applies to the object.

        Returns
        -------
        ndarray, shape (2, 3)
            Rows right, left: (F_x, F_y, tau_z), the pose part of Phiᵀ lam
            of each fingertip's two constraints.
        """
        return kinematics.contact_wrenches(self.params, ev.q, ev.lam, self.kappa)
