"""Radau IIA order 5 with its whole step in one compiled kernel call.

scipy's ``Radau`` (Hairer–Wanner II, §IV.8) spends ~0.75 ms of Python a step on
the pinch's 12-18 unknowns although the right-hand side and the Jacobian are
compiled (:meth:`~soft_gripper.core.fast.FastPinch.held_functions`): the
collocation iteration, the two LU factorisations and the error estimate are
numpy calls on tiny arrays.  :class:`CompiledRadau` is the same method, the same
error control and the same step-size and Jacobian-reuse decisions, with one
step done by the generated kernel ``radau_<variant>``
(:mod:`soft_gripper.core.generated.fast_kernels`, ``tools/gen_fast_kernels.py``)
that calls the compiled right-hand side and Jacobian itself.  The start of a
piece (f(t0, y0), the initial step, the first Jacobian) is scipy's
``__init__``; the dense output is the step's collocation polynomial, as
scipy's.  :class:`~soft_gripper.core.steppers.OdeSolverSegments` uses it for
``radau`` wherever the compiled kernels load (:attr:`~soft_gripper.core.
integrators.IntegratorRecord.compiled_step`); scipy's Radau (with LAPACK's LU,
:mod:`.lapack_lu`) stays the fallback and the reference
(``test/core/test_compiled_radau.py``).
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.integrate import DenseOutput
from scipy.integrate import Radau as _ScipyRadau

from .lapack_lu import _NON_FINITE


@functools.lru_cache(maxsize=1)
def coefficients() -> np.ndarray:
    """The kernel's coefficient vector ``K`` (36,), derived from the Radau IIA tableau.

    ``[c (3), e (3), μ_real, Re μ_c, Im μ_c, T (3×3), T⁻¹ (3×3), P (3×3)]`` (row-major):
    the nodes c = ((4 − √6)/10, (4 + √6)/10, 1); the error weights
    e = (−13 − 7√6, −13 + 7√6, −1)/3 of the embedded formula (Hairer–Wanner II,
    §IV.8, (8.20), divided by γ0 as scipy does); A⁻¹ = T diag(μ_real, [[α, −β],
    [β, α]]) T⁻¹ with μ_c = α − iβ, T's columns the real eigenvector and the real
    and imaginary parts of the complex one, each scaled to last entry 1 (and 0);
    and P, the collocation polynomial's coefficients Q = Zᵀ P (Q's column j
    multiplies x^(j+1)).
    """
    s6 = np.sqrt(6.0)
    c = np.array([(4 - s6) / 10, (4 + s6) / 10, 1.0])
    A = np.array(
        [
            [(88 - 7 * s6) / 360, (296 - 169 * s6) / 1800, (-2 + 3 * s6) / 225],
            [(296 + 169 * s6) / 1800, (88 + 7 * s6) / 360, (-2 - 3 * s6) / 225],
            [(16 - s6) / 36, (16 + s6) / 36, 1 / 9],
        ]
    )
    lam, V = np.linalg.eig(np.linalg.inv(A))
    ir = int(np.argmin(np.abs(lam.imag)))
    ic = int(np.argmax(lam.imag))  # eigenvalue α + iβ: its eigenvector's parts give α − iβ
    vr = (V[:, ir] / V[2, ir]).real
    vc = V[:, ic] / V[2, ic]
    T = np.column_stack([vr, vc.real, vc.imag])
    TI = np.linalg.inv(T)
    mu_r, mu_c = lam[ir].real, np.conj(lam[ic])
    e = np.array([-13 - 7 * s6, -13 + 7 * s6, -1.0]) / 3
    Pd = np.linalg.inv(np.vander(c, 4, increasing=True)[:, 1:]).T
    return np.concatenate(
        [c, e, [mu_r, mu_c.real, mu_c.imag], T.ravel(), TI.ravel(), Pd.ravel()]
    ).astype(float)


class _CollocationOutput(DenseOutput):
    """The step's collocation polynomial: y_old + Q [x, x², x³], x = (t − t_old)/h."""

    def __init__(self, t_old, t, y_old, Q):
        super().__init__(t_old, t)
        self.h, self.y_old, self.Q = t - t_old, y_old, Q

    def _call_impl(self, t):
        # Horner on columns: ~3x cheaper than the powers stacked and a matrix product
        # (the sampling calls this once per step with samples, every 1 ms of a run)
        x = (np.asarray(t, float) - self.t_old) / self.h
        Q, y0 = self.Q, self.y_old
        if x.ndim == 0:
            return y0 + x * (Q[:, 0] + x * (Q[:, 1] + x * Q[:, 2]))
        return y0[:, None] + x * (Q[:, 0:1] + x * (Q[:, 1:2] + x * Q[:, 2:3]))


class CompiledRadau(_ScipyRadau):
    """scipy's Radau IIA (order 5) with each step one call of a compiled kernel.

    Parameters
    ----------
    fun, t0, y0, t_bound, rtol, atol, jac
        As scipy's ``Radau`` (``jac`` callable: the analytic Jacobian of the
        same model as the kernel's); forward in time only.
    kernel : callable
        ``radau_<variant>`` of the compiled kernels.
    pinch : tuple of ndarray
        ``(P, U, G, Q)``: the parameters, the held inputs, the PID settings and
        the prescribed joint motion of the piece (:mod:`soft_gripper.core.fast`'s
        vectors), what ``fun`` and ``jac`` evaluate.
    """

    def __init__(self, fun, t0, y0, t_bound, *, kernel, pinch, **kwargs):
        if t_bound <= t0:
            raise ValueError("the compiled Radau integrates forward in time only")
        super().__init__(fun, t0, y0, t_bound, **kwargs)
        n = self.n
        self._kernel = kernel
        self._pinch = tuple(np.ascontiguousarray(a, float) for a in pinch)
        self._K = coefficients()
        self._atol = np.ascontiguousarray(np.broadcast_to(self.atol, (n,)), float)
        self._J = np.ascontiguousarray(self.J, float)
        self._LUr = np.empty((n, n))
        self._LUc = np.empty((n, n), complex)
        self._pr = np.empty(n, np.int64)
        self._pc = np.empty(n, np.int64)
        self._Z = np.zeros((3, n))
        self._f = np.ascontiguousarray(self.f, float)
        self._yold = np.empty(n)
        self._Qd = np.zeros((n, 3))
        self._ynew = np.empty(n)
        # [h_abs, h_abs_old, error_norm_old, current_jac, LUs valid, has dense output,
        #  t_old, t, t of a non-finite stage, its flag, its state (n)]: the kernel's docstring
        self._state = np.concatenate(
            [[self.h_abs, np.nan, np.nan, 1.0, 0.0, 0.0, t0, t0, 0.0, 0.0], np.zeros(n)]
        )
        self._cnt = np.array([self.nfev, self.njev, self.nlu], np.int64)

    def _step_impl(self):
        y = np.ascontiguousarray(self.y, float)
        st = self._state
        P, U, G, Q = self._pinch
        status = self._kernel(
            float(self.t),
            float(self.t_bound),
            y,
            P,
            U,
            G,
            Q,
            self._K,
            float(self.rtol),
            self._atol,
            float(self.newton_tol),
            self._J,
            self._LUr,
            self._pr,
            self._LUc,
            self._pc,
            self._Z,
            self._f,
            self._yold,
            self._Qd,
            self._ynew,
            st,
            self._cnt,
        )
        self.nfev, self.njev, self.nlu = (int(v) for v in self._cnt)
        if st[9] == 1.0:
            # the first non-finite stage: once through ``fun``, whose watch
            # (:class:`~soft_gripper.core.validity.NonFiniteWatch`) keeps it for the diagnosis
            st[9] = 2.0
            self.fun(st[8], st[10:].copy())
        if status == 1:
            return False, self.TOO_SMALL_STEP
        if status == 2:
            raise ValueError(_NON_FINITE)
        self.t_old, self.t = float(st[6]), float(st[7])
        self.y = self._ynew.copy()
        self.h_abs = float(st[0])
        self.sol = None  # built on demand (:meth:`_dense_output_impl`)
        return True, None

    def _dense_output_impl(self):
        return _CollocationOutput(self.t_old, self.t, self._yold.copy(), self._Qd.copy())
