"""scipy's Radau and BDF with their dense LU factorisations called in LAPACK directly.

The methods are scipy's, unchanged; only the two linear-algebra callbacks each
solver keeps (``self.lu``, ``self.solve_lu``, set in its ``__init__``) are
replaced.  Why: scipy's ``lu_factor`` and ``lu_solve`` wrap LAPACK's
``getrf``/``getrs`` in input validation and batching that cost several times
the factorisation itself for the pinch's 12-18 unknowns (measured with scipy
1.17: ``lu_solve`` ~10x ``getrs``, ``lu_factor`` ~4x ``getrf``), and Radau
calls them a dozen times a step.  The replacements keep what the wrappers
check that matters here: a non-finite matrix or right-hand side raises
``ValueError("array must not contain infs or NaNs")`` as ``lu_factor`` and
``lu_solve`` do (a trial state beyond the model's validity;
:func:`~soft_gripper.core.steppers._step` turns it into the diagnosis), and a
singular factor is returned as ``lu_factor`` returns it (the method's Newton
iteration then fails to converge and shortens the step).
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import BDF as _ScipyBDF
from scipy.integrate import Radau as _ScipyRadau
from scipy.linalg import get_lapack_funcs
from scipy.sparse import issparse

_NON_FINITE = "array must not contain infs or NaNs"


def _lapack(a: np.ndarray):
    """(getrf, getrs) of ``a``'s type (real for the Newton matrix, complex for Radau's pair)."""
    return get_lapack_funcs(("getrf", "getrs"), (a,))


class _DirectLU:
    """Mixin: after scipy's ``__init__``, dense ``lu``/``solve_lu`` straight to LAPACK."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        if issparse(self.J):
            return  # a sparse Jacobian keeps scipy's splu
        funcs = {}

        def lu(A):
            self.nlu += 1
            if not np.isfinite(A).all():
                raise ValueError(_NON_FINITE)
            key = A.dtype.char
            if key not in funcs:
                funcs[key] = _lapack(A)
            lu_, piv, info = funcs[key][0](A, overwrite_a=True)
            if info < 0:
                raise ValueError(f"illegal value in argument {-info} of the LU factorisation")
            return lu_, piv, funcs[key][1]

        def solve_lu(LU, b):
            if not np.isfinite(b).all():
                raise ValueError(_NON_FINITE)
            lu_, piv, getrs = LU
            x, info = getrs(lu_, piv, b, overwrite_b=True)
            if info != 0:
                raise ValueError(f"illegal value in argument {-info} of the LU solve")
            return x

        self.lu, self.solve_lu = lu, solve_lu


class Radau(_DirectLU, _ScipyRadau):
    """scipy's Radau IIA (order 5), its dense LU factorisations in LAPACK directly."""


class BDF(_DirectLU, _ScipyBDF):
    """scipy's variable-order BDF, its dense LU factorisations in LAPACK directly."""
