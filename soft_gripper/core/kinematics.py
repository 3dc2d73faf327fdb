"""Kinematics of the pinch and its four constraints (MODEL.md M1–M4′).

Full coordinate order (MODEL.md §1)::

    q = [x, y, theta, theta1, theta2, dn1, dn2, dt1, dt2]      index 0..8

The four constraints are, in this order, ``C1H, C2H`` (M3, holonomic) and
``R1, R2`` (M4′, the integrated rolling constraints; their time derivatives
are ``C1N, C2N`` of M4).  For each, :func:`constraints` returns the value,
the row of the Jacobian ``Phi = dC/dq`` (so ``C^N = Phi_N q̇``) and the
convective term ``Phi_dot q̇`` (the constraint's second time derivative
with ``q̈ = 0``), all derived by hand and checked against finite
differences in ``test/core/test_kinematics.py``.

Scalar ``math`` on purpose: this runs in the integrator's inner loop, where
numpy's per-call overhead on 9-vectors would dominate.
"""
from __future__ import annotations

import math

import numpy as np

from .params import GripperParams

X, Y, TH, TH1, TH2, DN1, DN2, DT1, DT2 = range(9)
COORDINATE_NAMES = ("x", "y", "theta", "theta1", "theta2", "dn1", "dn2", "dt1", "dt2")
CONSTRAINT_NAMES = ("C1H", "C2H", "R1", "R2")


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
    return (p.W_fi - p.L * s1 - p.d_fi * c1, p.L * c1 - p.d_fi * s1,
            -p.W_fi + p.L * s2 + p.d_fi * c2, p.L * c2 - p.d_fi * s2)


class Geometry:
    """Everything the constraints need at one configuration, computed once.

    Attributes (all floats, SI): ``c, s`` = cos θ, sin θ; ``O1, O2`` centres;
    ``dO1, dO2`` their derivatives in θ₁, θ₂; ``ddO1, ddO2`` the second
    derivatives; ``P1 = O1 − G`` and ``P2 = G − O2`` with their components
    along e and t (``P1e, P1t, P2e, P2t``); relative angles ``thp1, thp2``.
    """

    __slots__ = ("c", "s", "O1", "O2", "dO1", "dO2", "ddO1", "ddO2",
                 "P1e", "P1t", "P2e", "P2t", "thp1", "thp2")

    def __init__(self, p: GripperParams, x: float, y: float, th: float,
                 th1: float, th2: float):
        L, dfi, W = p.L, p.d_fi, p.W_fi
        c, s = math.cos(th), math.sin(th)
        c1, s1 = math.cos(th1), math.sin(th1)
        c2, s2 = math.cos(th2), math.sin(th2)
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
    a, w = p.a, 0.5 * p.W_obj
    g = Geometry(p, q[X], q[Y], q[TH], q[TH1], q[TH2])
    c, s = g.c, g.s
    C = [g.P1e - (a - q[DN1]) - w,
         g.P2e - (a - q[DN2]) - w,
         -g.P1t + a * g.thp1 + q[DT1] - kappa[0],
         g.P2t + a * g.thp2 + q[DT2] - kappa[1]]
    dO1e = g.dO1[0] * c + g.dO1[1] * s
    dO1t = -g.dO1[0] * s + g.dO1[1] * c
    dO2e = g.dO2[0] * c + g.dO2[1] * s
    dO2t = -g.dO2[0] * s + g.dO2[1] * c
    Phi = np.zeros((4, 9))
    Phi[0, X], Phi[0, Y], Phi[0, TH], Phi[0, TH1], Phi[0, DN1] = -c, -s, g.P1t, dO1e, 1.0
    Phi[1, X], Phi[1, Y], Phi[1, TH], Phi[1, TH2], Phi[1, DN2] = c, s, g.P2t, -dO2e, 1.0
    Phi[2, X], Phi[2, Y], Phi[2, TH], Phi[2, TH1], Phi[2, DT1] = -s, c, g.P1e - a, a - dO1t, 1.0
    Phi[3, X], Phi[3, Y], Phi[3, TH], Phi[3, TH2], Phi[3, DT2] = -s, c, a - g.P2e, a - dO2t, 1.0
    gamma = convective_terms(g, qd)
    return C, Phi, gamma, g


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
    return [a1e * w1 * w1 + 2.0 * v1t * thd - g.P1e * t2,
            -a2e * w2 * w2 + 2.0 * v2t * thd - g.P2e * t2,
            -a1t * w1 * w1 + 2.0 * v1e * thd + g.P1t * t2,
            -a2t * w2 * w2 - 2.0 * v2e * thd - g.P2t * t2]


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
