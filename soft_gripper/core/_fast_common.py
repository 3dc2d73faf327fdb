"""Helpers shared by the numba kernels of :mod:`soft_gripper.core._fast_kernels`.

Importing this module requires numba; :mod:`soft_gripper.core.fast` imports
it only when numba is available.
"""
import numpy as np
from numba import njit

from . import _generated as _g

# the generated straight-line code, compiled (cached on disk next to the source)
for _name in dir(_g):
    if _name.startswith(("qdd_", "jac_")):
        globals()[_name] = njit(cache=True)(getattr(_g, _name))


@njit(cache=True)
def pid_torques(y, nq, G, Ul, out, D):
    """PID law of :mod:`soft_gripper.core.pid` (M15) inside the kernels.

    Writes the torques into ``Ul[0:2]``; the integral rates into
    ``out[2 nq:]`` (if given); and into ``D[i]`` (if given) the derivatives
    (∂u/∂θ, ∂u/∂θ̇, ∂u/∂z, ∂ż/∂θ) of joint i.
    """
    if G[0] == 0.0:
        return
    kp, kd, ki, umax, imax, aw = G[1], G[2], G[3], G[4], G[5], G[6]
    for i in range(2):
        e = y[3 + i] - G[7 + i]
        w = y[nq + 3 + i]
        z = y[2 * nq + i]
        uu = -kp * e - kd * w - ki * z
        u = min(max(uu, -umax), umax)
        Ul[i] = u
        zd = e
        if (z >= imax and e > 0) or (z <= -imax and e < 0):
            zd = 0.0
        elif aw != 0.0 and ((uu > umax and e < 0) or (uu < -umax and e > 0)):
            zd = 0.0
        if out is not None:
            out[2 * nq + i] = zd
        if D is not None:
            sat = uu > umax or uu < -umax
            D[i, 0] = 0.0 if sat else -kp
            D[i, 1] = 0.0 if sat else -kd
            D[i, 2] = 0.0 if sat else -ki
            D[i, 3] = 0.0 if zd == 0.0 and e != 0.0 else 1.0


@njit(cache=True)
def lu_factor(A, piv):
    """In-place LU with partial pivoting (n ≤ 20: cheaper than a LAPACK call)."""
    n = A.shape[0]
    for k in range(n):
        p = k
        m = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > m:
                m = abs(A[i, k])
                p = i
        piv[k] = p
        if p != k:
            for j in range(n):
                tmp = A[k, j]
                A[k, j] = A[p, j]
                A[p, j] = tmp
        d = A[k, k]
        if d == 0.0:
            continue
        for i in range(k + 1, n):
            A[i, k] /= d
            l = A[i, k]
            if l != 0.0:
                for j in range(k + 1, n):
                    A[i, j] -= l * A[k, j]


@njit(cache=True)
def lu_solve(A, piv, b):
    n = A.shape[0]
    x = b.copy()
    for k in range(n):
        p = piv[k]
        if p != k:
            tmp = x[k]
            x[k] = x[p]
            x[p] = tmp
    for i in range(n):
        s = x[i]
        for j in range(i):
            s -= A[i, j] * x[j]
        x[i] = s
    for i in range(n - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, n):
            s -= A[i, j] * x[j]
        x[i] = s / A[i, i]
    return x
