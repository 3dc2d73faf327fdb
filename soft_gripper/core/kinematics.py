"""Kinematics of the pinch and its four constraints (docs/model.md M1–M4′).

Full coordinate order (docs/model.md §1)::

    q = [x, y, theta, theta1, theta2, dn1, dn2, dt1, dt2]      index 0..8

The four constraints are, in this order, ``C1H, C2H`` (M3, holonomic) and
``R1, R2`` (M4′, the integrated rolling constraints; their time derivatives
are ``C1N, C2N`` of M4).  For each, :func:`constraints` returns the value,
the row of the Jacobian ``Phi = dC/dq`` (so ``C^N = Phi_N q̇``) and the
convective term ``Phi_dot q̇`` (the constraint's second time derivative
with ``q̈ = 0``), all derived by hand and checked against finite
differences in ``test/core/test_kinematics.py``.

Scalar ``math`` on floats on purpose: this runs in the integrator's inner
loop, where numpy's per-call overhead on 9-vectors would dominate.  The same
code takes arrays (:class:`Geometry` switches to numpy's trigonometry), so the
vectorised sample table of :func:`soft_gripper.core.steppers.sample_block`
and the contact wrenches of a whole run (:func:`contact_wrenches`) use these
formulas too: the kinematics is written once.
"""

from __future__ import annotations

import math

import numpy as np

from .params import GripperParams

X, Y, TH, TH1, TH2, DN1, DN2, DT1, DT2 = range(9)
COORDINATE_NAMES = ("x", "y", "theta", "theta1", "theta2", "dn1", "dn2", "dt1", "dt2")
CONSTRAINT_NAMES = ("C1H", "C2H", "R1", "R2")


def coordinates(pose, joints, dn=(0.0, 0.0), dt=(0.0, 0.0)) -> np.ndarray:
    """The nine coordinates of docs/model.md §1 from their parts, shape (9,).

    Parameters
    ----------
    pose : array_like, shape (3,)
        The object's x, y (m) and θ (rad).
    joints : array_like, shape (2,)
        θ₁, θ₂, rad.
    dn, dt : array_like, shape (2,), optional
        Normal and tangential deformations of the two fingertips, m (zero by default).
    """
    q = np.zeros(9)
    q[[X, Y, TH]] = pose
    q[[TH1, TH2]] = joints
    q[[DN1, DN2]] = dn
    q[[DT1, DT2]] = dt
    return q


def fingertip_centres(p: GripperParams, th1, th2):
    """O₁, O₂ of (M1) in ``gripper_base`` (m).

    Parameters
    ----------
    th1, th2 : float or array_like, rad
        Joint angles, positive inward.

    Returns
    -------
    (O1x, O1y, O2x, O2y)
        Each broadcast to the shape of the inputs.
    """
    s1, c1 = np.sin(th1), np.cos(th1)
    s2, c2 = np.sin(th2), np.cos(th2)
    return (
        p.W_fi - p.L * s1 - p.d_fi * c1,
        p.L * c1 - p.d_fi * s1,
        -p.W_fi + p.L * s2 + p.d_fi * c2,
        p.L * c2 - p.d_fi * s2,
    )


class Geometry:
    """Everything the constraints need at one configuration, computed once.

    Floats give floats (``math``); arrays of configurations broadcast (numpy).
    Attributes (SI): ``c, s`` = cos θ, sin θ; ``O1, O2`` centres;
    ``dO1, dO2`` their derivatives in θ₁, θ₂; ``ddO1, ddO2`` the second
    derivatives; ``P1 = O1 − G`` and ``P2 = G − O2`` with their components
    along e and t (``P1e, P1t, P2e, P2t``); relative angles ``thp1, thp2``.
    """

    __slots__ = (
        "c",
        "s",
        "O1",
        "O2",
        "dO1",
        "dO2",
        "ddO1",
        "ddO2",
        "P1e",
        "P1t",
        "P2e",
        "P2t",
        "thp1",
        "thp2",
    )

    def __init__(self, p: GripperParams, x, y, th, th1, th2):
        L, dfi, W = p.L, p.d_fi, p.W_fi
        # only the angles decide: math on floats (the inner loop), numpy on arrays
        scalar = isinstance(th, float) and isinstance(th1, float) and isinstance(th2, float)
        cos, sin = (math.cos, math.sin) if scalar else (np.cos, np.sin)
        c, s = cos(th), sin(th)
        c1, s1 = cos(th1), sin(th1)
        c2, s2 = cos(th2), sin(th2)
        O1 = (W - L * s1 - dfi * c1, L * c1 - dfi * s1)
        O2 = (-W + L * s2 + dfi * c2, L * c2 - dfi * s2)
        self.c, self.s = c, s
        self.O1, self.O2 = O1, O2
        self.dO1 = (-L * c1 + dfi * s1, -L * s1 - dfi * c1)
        self.dO2 = (L * c2 - dfi * s2, -L * s2 - dfi * c2)
        self.ddO1 = (L * s1 + dfi * c1, -L * c1 + dfi * s1)
        self.ddO2 = (-L * s2 - dfi * c2, -L * c2 + dfi * s2)
        p1x, p1y = O1[0] - x, O1[1] - y
        p2x, p2y = x - O2[0], y - O2[1]
        # e = (c, s), t = (-s, c)  (M2)
        self.P1e, self.P1t = p1x * c + p1y * s, -p1x * s + p1y * c
        self.P2e, self.P2t = p2x * c + p2y * s, -p2x * s + p2y * c
        self.thp1, self.thp2 = th1 - th, th2 + th


def constraints(p: GripperParams, q, qd, kappa=(0.0, 0.0)):
    """Values, Jacobian rows and convective terms of the four constraints.

    Parameters
    ----------
    q, qd : sequence of 9 floats
        Full coordinates and velocities (order of this module's docstring).
    kappa : (float, float)
        Contact constants κ₁, κ₂ of (M4′), m.

    Returns
    -------
    C : list of 4 floats
        ``[C1H, C2H, R1, R2]`` (m).
    Phi : ndarray, shape (4, 9)
        ``dC/dq``; its rows 2, 3 are the coefficients of (M4).
    gamma : list of 4 floats
        ``Phi_dot @ qd`` (m/s²).
    geo : Geometry
    """
    g = Geometry(p, q[X], q[Y], q[TH], q[TH1], q[TH2])
    C = constraint_values(p, g, q[DN1], q[DN2], q[DT1], q[DT2], kappa)
    Phi = np.zeros((4, 9))
    for r, row in enumerate(jacobian_rows(p, g)):
        for j, v in row:
            Phi[r, j] = v
    gamma = convective_terms(g, qd)
    return C, Phi, gamma, g


def constraint_values(p: GripperParams, g: Geometry, dn1, dn2, dt1, dt2, kappa=(0.0, 0.0)):
    """``[C1H, C2H, R1, R2]`` of (M3), (M4′) (m); floats or broadcasting arrays."""
    a, w = p.a, 0.5 * p.W_obj
    return [
        g.P1e - (a - dn1) - w,
        g.P2e - (a - dn2) - w,
        -g.P1t + a * g.thp1 + dt1 - kappa[0],
        g.P2t + a * g.thp2 + dt2 - kappa[1],
    ]


def jacobian_rows(p: GripperParams, g: Geometry):
    """Non-zero entries of ``Phi = dC/dq``: per constraint a tuple of (column, value).

    Rows C1H, C2H, R1, R2; the rows of R are the coefficients of (M4).
    Floats or broadcasting arrays, as ``g``.
    """
    a, c, s = p.a, g.c, g.s
    dO1e = g.dO1[0] * c + g.dO1[1] * s
    dO1t = -g.dO1[0] * s + g.dO1[1] * c
    dO2e = g.dO2[0] * c + g.dO2[1] * s
    dO2t = -g.dO2[0] * s + g.dO2[1] * c
    return (
        ((X, -c), (Y, -s), (TH, g.P1t), (TH1, dO1e), (DN1, 1.0)),
        ((X, c), (Y, s), (TH, g.P2t), (TH2, -dO2e), (DN2, 1.0)),
        ((X, -s), (Y, c), (TH, g.P1e - a), (TH1, a - dO1t), (DT1, 1.0)),
        ((X, -s), (Y, c), (TH, a - g.P2e), (TH2, a - dO2t), (DT2, 1.0)),
    )


def contact_wrenches(p: GripperParams, q, lam, kappa=(0.0, 0.0)):
    """Force (N) and torque about G (N·m) that each fingertip applies to the object.

    The pose part of ``Phiᵀ lam`` of each fingertip's two constraints (M11):
    fingertip i contributes ``Phi[i, :3] λᵢᴴ + Phi[2 + i, :3] λᵢᴺ``.

    Parameters
    ----------
    q : array_like, shape (..., 9)
        Full coordinates.
    lam : array_like, shape (..., 4)
        Multipliers ``[λ1H, λ2H, λ1N, λ2N]`` (N).

    Returns
    -------
    ndarray, shape (..., 2, 3)
        ``[..., tip, :] = (F_x, F_y, tau_z)``, tips right, left.
    """
    q, lam = np.asarray(q, float), np.asarray(lam, float)
    if q.ndim == 1:  # one configuration (a control period): plain floats
        g = Geometry(p, *(float(q[i]) for i in (X, Y, TH, TH1, TH2)))
        lam = lam.tolist()
    else:
        g = Geometry(p, *(q[..., i] for i in (X, Y, TH, TH1, TH2)))
        lam = [lam[..., r] for r in range(4)]
    rows = jacobian_rows(p, g)
    out = np.zeros(q.shape[:-1] + (2, 3))
    for tip in range(2):
        for r in (tip, 2 + tip):
            for j, v in rows[r]:
                if j < 3:
                    out[..., tip, j] += v * lam[r]
    return out


def convective_terms(g: Geometry, qd):
    """``Phi_dot q̇`` of the four constraints: d²C/dt² at ``q̈ = 0``."""
    c, s = g.c, g.s
    xd, yd, thd, w1, w2 = qd[X], qd[Y], qd[TH], qd[TH1], qd[TH2]
    # relative velocities V1 = Ȯ1 − Ġ, V2 = Ġ − Ȯ2 and their e, t components
    v1x, v1y = g.dO1[0] * w1 - xd, g.dO1[1] * w1 - yd
    v2x, v2y = xd - g.dO2[0] * w2, yd - g.dO2[1] * w2
    v1e, v1t = v1x * c + v1y * s, -v1x * s + v1y * c
    v2e, v2t = v2x * c + v2y * s, -v2x * s + v2y * c
    a1e = g.ddO1[0] * c + g.ddO1[1] * s
    a1t = -g.ddO1[0] * s + g.ddO1[1] * c
    a2e = g.ddO2[0] * c + g.ddO2[1] * s
    a2t = -g.ddO2[0] * s + g.ddO2[1] * c
    t2 = thd * thd
    return [
        a1e * w1 * w1 + 2.0 * v1t * thd - g.P1e * t2,
        -a2e * w2 * w2 + 2.0 * v2t * thd - g.P2e * t2,
        -a1t * w1 * w1 + 2.0 * v1e * thd + g.P1t * t2,
        -a2t * w2 * w2 - 2.0 * v2e * thd - g.P2t * t2,
    ]


def pose_hessians(g: Geometry):
    """Hessians of ``[C1H, C2H, R1, R2]`` in the pose (x, y, θ), joints fixed.

    Returns
    -------
    ndarray, shape (4, 3, 3)
        Only the (x, θ), (y, θ) and (θ, θ) entries are non-zero: the
        constraints are linear in x, y at fixed θ.
    """
    c, s = g.c, g.s
    H = np.zeros((4, 3, 3))
    # C1H = P1·e − ...: d/dθ = P1·t, d/dx P1·t = s, d/dy P1·t = −c, d²/dθ² = −P1·e
    H[0, 0, 2] = H[0, 2, 0] = s
    H[0, 1, 2] = H[0, 2, 1] = -c
    H[0, 2, 2] = -g.P1e
    # C2H = P2·e − ...: d/dθ = P2·t, d/dx P2·t = −s, d/dy = c, d²/dθ² = −P2·e
    H[1, 0, 2] = H[1, 2, 0] = -s
    H[1, 1, 2] = H[1, 2, 1] = c
    H[1, 2, 2] = -g.P2e
    # R1 = −P1·t − aθ + ...: d/dθ = P1·e − a; d/dx P1·e = −c, d/dy = −s; d²/dθ² = P1·t
    H[2, 0, 2] = H[2, 2, 0] = -c
    H[2, 1, 2] = H[2, 2, 1] = -s
    H[2, 2, 2] = g.P1t
    # R2 = P2·t + aθ + ...: d/dθ = −P2·e + a; d/dx (−P2·e) = −c, d/dy = −s; d²/dθ² = −P2·t
    H[3, 0, 2] = H[3, 2, 0] = -c
    H[3, 1, 2] = H[3, 2, 1] = -s
    H[3, 2, 2] = -g.P2t
    return H


def kappa_from_state(p: GripperParams, q9) -> tuple[float, float]:
    """Contact constants κ₁, κ₂ that make (M4′) hold at ``q9`` (docs/model.md §6).

    ``κ₁ = GQ₁ + a(θ₁ − θ) + d_t1``, ``κ₂ = GQ₂ + a(θ₂ + θ) + d_t2``: the
    rolling constraints' values at κ = 0.
    """
    C, _, _, _ = constraints(p, q9, [0.0] * 9, (0.0, 0.0))
    return C[2], C[3]
