"""Fingertip force laws: the parallel distributed model and the radial one.

Parallel distributed model (docs/model.md M5; paper eqs. 2–6), for one fingertip
with maximum normal displacement ``d``, tangential displacement ``d_t`` and
relative angle ``theta_p`` between back plate and object face::

    U_perp = pi E d^3 / (3 cos^2 theta_p)
    U_tan  = pi E (d d_t^2 + sigma d^2 d_t tan theta_p),   sigma = -1 (corrected)
    F_perp = pi E d^2 / cos theta_p                          (paper eq. 2)

Radial model (Arimoto; docs/model.md M6): ``U = pi E d^3 / 3``, ``F = pi E d^2``.

``d`` enters as ``max(d, 0)`` so that the energies stay smooth at first
contact (docs/model.md §9).  Every function is vectorised: arguments broadcast as
numpy arrays, and plain floats give plain floats.

One implementation of each law: the ``*_law`` functions are the equations,
by arithmetic only, on ``dp = max(d, 0)``; the ``*_cs`` kernels (``cos
theta_p`` and ``tan theta_p`` precomputed, what the dynamics and the
equilibrium call per evaluation) and the public functions call them; the
generated dynamics (``tools/gen_dynamics.py``, sympy) and the compiled
equilibrium (``tools/gen_fast_kernels.py``) are produced from their source.
A change of the law is a change here and a regeneration
(``test/test_generated.py`` fails until it is done).
"""

from __future__ import annotations

import math

import numpy as np


def _pos(d):
    """max(d, 0) by arithmetic: valid for floats and arrays alike."""
    return d * (d > 0)


# --------------------------------------------------------------------------
# the law itself, written once (docs/model.md M5, M6)
#
# Arguments: ``dp = max(d, 0)``, ``on = [d > 0]`` (1 or 0), ``dt``, ``c = cos
# theta_p``, ``tau = tan theta_p``, ``k = pi E``, ``sigma``.  Arithmetic with
# integer literals only, so that the same source runs on floats and numpy
# arrays, compiles with numba, and builds sympy expressions: tools/gen_dynamics.py
# differentiates these functions symbolically (the dynamics' Jacobian), and
# tools/gen_fast_kernels.py copies their source into the compiled equilibrium
# (listed in COMPILED_LAW).  ``on`` multiplies the terms that would leave a
# force at d = 0 from the d_t^2 term: the energy vanishes identically without
# contact.


def parallel_energy_law(dp, dt, c, tau, k, sigma):
    """U_par of (M5)."""
    return k * (dp * dp * dp / (3 * c * c) + dp * dt * dt + sigma * dp * dp * dt * tau)


def parallel_gradient_law(dp, on, dt, c, tau, k, sigma):
    """(dU/dd, dU/dd_t, dU/dtheta_p) of (M5)."""
    s2 = 1 / (c * c)
    u_d = k * (dp * dp * s2 + dt * dt + 2 * sigma * dp * dt * tau) * on
    u_t = k * (2 * dp * dt + sigma * dp * dp * tau)
    u_th = k * (2 * dp * dp * dp * tau * s2 / 3 + sigma * dp * dp * dt * s2)
    return u_d, u_t, u_th


def parallel_hessian_law(dp, on, dt, c, tau, k, sigma):
    """Second derivatives of (M5): (dd, d dt, d th, dt dt, dt th, th th)."""
    s2 = 1 / (c * c)
    h_dd = k * (2 * dp * s2 + 2 * sigma * dt * tau) * on
    h_dt = k * (2 * dt + 2 * sigma * dp * tau) * on
    h_dth = k * (2 * dp * dp * tau * s2 + 2 * sigma * dp * dt * s2)
    h_tt = k * 2 * dp
    h_tth = k * sigma * dp * dp * s2
    h_thth = k * (
        2 * dp * dp * dp * s2 * (s2 + 2 * tau * tau) / 3 + 2 * sigma * dp * dp * dt * tau * s2
    )
    return h_dd, h_dt, h_dth, h_tt, h_tth, h_thth


def radial_energy_law(dp, k):
    """U_rad of (M6)."""
    return k * dp * dp * dp / 3


def radial_gradient_law(dp, k):
    """dU_rad/dd = pi E d^2 (M6)."""
    return k * dp * dp


def radial_hessian_law(dp, k):
    """d^2 U_rad / dd^2 (M6)."""
    return 2 * k * dp


#: The functions that tools/gen_fast_kernels.py copies into compiled code.
COMPILED_LAW = (
    parallel_gradient_law,
    parallel_hessian_law,
    radial_gradient_law,
    radial_hessian_law,
)


# --------------------------------------------------------------------------
# kernels on d (cos/tan precomputed): the law with dp = max(d, 0), on = [d > 0]


def parallel_energy_cs(d, dt, c, tau, E, sigma):
    """U_par of (M5) given ``c = cos theta_p``, ``tau = tan theta_p``."""
    return parallel_energy_law(_pos(d), dt, c, tau, math.pi * E, sigma)


def parallel_gradient_cs(d, dt, c, tau, E, sigma):
    """(dU/dd, dU/dd_t, dU/dtheta_p) of (M5).

    dU/dd is the normal contact force along the deformation (the holonomic
    multiplier at rest), dU/dd_t the tangential one.
    """
    return parallel_gradient_law(_pos(d), d > 0, dt, c, tau, math.pi * E, sigma)


def parallel_hessian_cs(d, dt, c, tau, E, sigma):
    """Second derivatives of (M5) as the six entries
    (dd, d dt, d th, dt dt, dt th, th th)."""
    return parallel_hessian_law(_pos(d), d > 0, dt, c, tau, math.pi * E, sigma)


def radial_energy_cs(d, E):
    """U_rad of (M6)."""
    return radial_energy_law(_pos(d), math.pi * E)


def radial_gradient_cs(d, E):
    """dU_rad/dd = pi E d^2 (the radial force, M6)."""
    return radial_gradient_law(_pos(d), math.pi * E)


def radial_hessian_cs(d, E):
    """d^2 U_rad / dd^2."""
    return radial_hessian_law(_pos(d), math.pi * E)


# --------------------------------------------------------------------------
# public, vectorised API (angles in rad)


def parallel_energy(d, dt, theta_p, E, sigma=-1.0):
    """Potential energy U_par (J) of one parallel-model fingertip, (M5).

    Parameters
    ----------
    d, dt : array_like, m
        Maximum normal and tangential displacement.
    theta_p : array_like, rad
        Relative angle between back plate and object face.
    E : float, Pa
        Young's modulus.
    sigma : float
        Sign of the tangential coupling (-1 corrected, +1 as printed).

    Returns
    -------
    ndarray or float
        Broadcast shape of the inputs.
    """
    d, dt, theta_p = _as(d), _as(dt), _as(theta_p)
    return parallel_energy_cs(d, dt, np.cos(theta_p), np.tan(theta_p), E, sigma)


def parallel_gradient(d, dt, theta_p, E, sigma=-1.0):
    """Gradient of (M5): tuple (dU/dd, dU/dd_t, dU/dtheta_p), each broadcast."""
    d, dt, theta_p = _as(d), _as(dt), _as(theta_p)
    return parallel_gradient_cs(d, dt, np.cos(theta_p), np.tan(theta_p), E, sigma)


def parallel_hessian(d, dt, theta_p, E, sigma=-1.0):
    """Hessian of (M5) as an array of shape ``(..., 3, 3)`` in (d, d_t, theta_p)."""
    d, dt, theta_p = _as(d), _as(dt), _as(theta_p)
    h = parallel_hessian_cs(d, dt, np.cos(theta_p), np.tan(theta_p), E, sigma)
    h = np.broadcast_arrays(*[np.asarray(x, dtype=float) for x in h])
    dd, ddt, dth, tt, tth, thth = h
    return np.stack(
        [
            np.stack([dd, ddt, dth], -1),
            np.stack([ddt, tt, tth], -1),
            np.stack([dth, tth, thth], -1),
        ],
        -2,
    )


def parallel_normal_force(d, theta_p, E):
    """F_perp = pi E d^2 / cos theta_p (N), perpendicular to the back plate (paper 2).

    This is the force of Fig. 7: the fingertip pressed on a plane with no
    tangential displacement.
    """
    d, theta_p = _as(d), _as(theta_p)
    d = _pos(d)
    return math.pi * E * d * d / np.cos(theta_p)


def radial_energy(d, E):
    """U_rad = pi E d^3 / 3 (J), (M6); no dependence on the relative angle."""
    return radial_energy_cs(_as(d), E)


def radial_force(d, theta_p, E):
    """F_radial = pi E d^2 (N) through the fingertip centre (paper 1, M6).

    ``theta_p`` is accepted (and broadcast) to make the independence explicit.
    """
    d, theta_p = np.broadcast_arrays(_as(d), _as(theta_p))
    return radial_gradient_cs(d, E) + 0.0 * theta_p


def cap_edge_angle(d, theta_p, a):
    """|theta_p| + arccos(1 - d/a) (rad): the flattened cap's edge angle (docs/model.md §9).

    The closed forms hold while this is below pi/2 and d < a.
    """
    if isinstance(d, float) and isinstance(theta_p, float):
        # the same expression on scalars (the validity check of every control period,
        # where numpy's per-call cost on scalars was ~60 % of the period's Python time)
        return abs(theta_p) + math.acos(min(max(1.0 - max(d, 0.0) / a, -1.0), 1.0))
    d, theta_p = _as(d), _as(theta_p)
    return np.abs(theta_p) + np.arccos(np.clip(1.0 - _pos(d) / a, -1.0, 1.0))


def _as(x):
    return x if isinstance(x, float) else np.asarray(x, dtype=float)
