"""Helpers shared by the numba kernels of :mod:`soft_gripper.core.generated.fast_kernels`.

Importing this module requires numba; :mod:`soft_gripper.core.fast` imports
it only when numba is available.
"""

from numba import njit

from .generated import dynamics as _g

# the generated straight-line code, compiled (cached on disk next to the source)
for _name in dir(_g):
    if _name.startswith(("qdd_", "jac_")):
        globals()[_name] = njit(cache=True)(getattr(_g, _name))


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
    x = b.copy()
    lu_solve_into(A, piv, x)
    return x


@njit(cache=True)
def lu_solve_into(A, piv, x):
    """:func:`lu_solve` in place: ``x`` holds the right-hand side and gets the solution."""
    n = A.shape[0]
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
