"""Fixed-step integrators in scipy's ``OdeSolver`` contract.

A fixed step suits a fixed control period: the simulated hardware advances
exactly one period per torque command.  The last step of an interval is
shortened to land on ``t_bound``.  Dense output is the cubic Hermite
interpolant through both ends (value and slope), accurate to O(h⁴).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import DenseOutput, OdeSolver
from scipy.linalg import lu_factor, lu_solve

#: Relative perturbation of the finite-difference Jacobian: √eps balances
#: truncation against rounding for a first-order difference (Hairer–Wanner II, §IV.8).
FD_REL_STEP = math.sqrt(np.finfo(float).eps)
#: The γ = 1 + 1/√2 of Verwer et al.'s ROS2 makes the method L-stable (Verwer et al. 1999).
ROSW2_GAMMA = 1.0 + 1.0 / math.sqrt(2.0)


class HermiteDense(DenseOutput):
    """Cubic Hermite interpolant on one step."""

    def __init__(self, t_old, t, y_old, y, f_old, f):
        super().__init__(t_old, t)
        self.h = t - t_old
        self.y_old, self.y_new, self.f_old, self.f_new = y_old, y, f_old, f

    def _call_impl(self, t):
        s = (np.asarray(t) - self.t_old) / self.h
        h00 = 2 * s**3 - 3 * s**2 + 1
        h10 = s**3 - 2 * s**2 + s
        h01 = -2 * s**3 + 3 * s**2
        h11 = s**3 - s**2
        if np.ndim(s) == 0:
            return (
                h00 * self.y_old
                + h10 * self.h * self.f_old
                + h01 * self.y_new
                + h11 * self.h * self.f_new
            )
        return (
            np.outer(self.y_old, h00)
            + np.outer(self.h * self.f_old, h10)
            + np.outer(self.y_new, h01)
            + np.outer(self.h * self.f_new, h11)
        )


class FixedStepSolver(OdeSolver):
    """Base of the fixed-step methods: step size, end-point slope, dense output."""

    def __init__(self, fun, t0, y0, t_bound, *, step_s: float):
        super().__init__(fun, t0, y0, t_bound, vectorized=False)
        if not (step_s > 0 and math.isfinite(step_s)):
            raise ValueError(f"step_s = {step_s!r}: must be positive and finite")
        self.step_s = float(step_s)
        self.f = self.fun(self.t, self.y)
        self._old = None

    def restart(self, t_bound: float) -> None:
        """Continue from the current state to a new ``t_bound``.

        For a control loop: the inputs held by ``fun`` may have changed, so
        the end-point slope is re-evaluated; method state such as a
        Jacobian is kept.
        """
        self.t_bound = float(t_bound)
        self.status = "running"
        self.f = self.fun(self.t, self.y)

    def _next_h(self):
        h = min(self.step_s, abs(self.t_bound - self.t))
        # land exactly on t_bound instead of leaving a sliver of rounding size
        if abs(self.t_bound - self.t) - h < 1e-12 * max(1.0, abs(self.t_bound)):
            h = abs(self.t_bound - self.t)
        return h * self.direction

    def _advance(self, y_new, h):
        if not np.all(np.isfinite(y_new)):
            return False, (
                f"non-finite state after a step of {abs(h):.3e} s at t = "
                f"{self.t:.6f} s (the step is beyond the method's stability "
                f"limit, or the model diverged)"
            )
        t_new = self.t_bound if abs(self.t_bound - (self.t + h)) < 1e-12 else self.t + h
        f_new = self.fun(t_new, y_new)
        self._old = (self.t, self.y, self.f)
        self.t, self.y, self.f = t_new, y_new, f_new
        return True, None

    def _dense_output_impl(self):
        t_old, y_old, f_old = self._old
        return HermiteDense(t_old, self.t, y_old, self.y, f_old, self.f)


class RK4(FixedStepSolver):
    """Classical explicit Runge–Kutta of order 4 (Hairer–Nørsett–Wanner I, §II.1).

    Explicit: stable only for ``h |λ| ≲ 2.785`` on the real axis, i.e.
    steps below ≈ 2.5e-5 s on the default scene (docs/model.md §5).
    """

    def _step_impl(self):
        h, t, y, fun = self._next_h(), self.t, self.y, self.fun
        k1 = self.f
        k2 = fun(t + 0.5 * h, y + 0.5 * h * k1)
        k3 = fun(t + 0.5 * h, y + 0.5 * h * k2)
        k4 = fun(t + h, y + h * k3)
        return self._advance(y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4), h)


class RosenbrockW2(FixedStepSolver):
    """Two-stage Rosenbrock-W method, ROS2 of Verwer, Spee, Blom, Hundsdorfer (1999)::

        (I − γ h J) k1 = f(t, y)
        (I − γ h J) k2 = f(t + h, y + h k1) − 2 k1
        y⁺ = y + h (3/2 k1 + 1/2 k2),        γ = 1 + 1/√2

    Order 2 for *any* matrix J (a W-method), L-stable when J is the exact
    Jacobian: the stiff modes of the pinch (eigenvalues near −1e5 s⁻¹) are
    damped at a 1 ms step.  Because order does not depend on J, the Jacobian
    is refreshed only every ``jac_every`` steps (and the LU factorisation of
    ``I − γhJ`` reused in between), Hairer–Wanner II, §IV.7.

    Parameters
    ----------
    jac : callable ``(t, y) -> ndarray (n, n)``, optional
        Analytic Jacobian; forward differences if None (n extra evaluations).
    jac_every : int
        Steps between Jacobian refreshes.
    """

    def __init__(self, fun, t0, y0, t_bound, *, step_s: float, jac=None, jac_every: int = 10):
        super().__init__(fun, t0, y0, t_bound, step_s=step_s)
        self._jac = jac
        self.jac_every = int(jac_every)
        self._lu = None
        self._lu_h = None
        self._steps_since_jac = 0

    def _jacobian(self, t, y, f):
        self.njev += 1
        if self._jac is not None:
            return np.asarray(self._jac(t, y), float)
        n = y.size
        J = np.empty((n, n))
        for j in range(n):
            dy = FD_REL_STEP * max(abs(y[j]), 1e-6)
            yp = y.copy()
            yp[j] += dy
            J[:, j] = (self.fun(t, yp) - f) / dy
        return J

    def _step_impl(self):
        h, t, y, f = self._next_h(), self.t, self.y, self.f
        if self._lu is None or self._steps_since_jac >= self.jac_every or h != self._lu_h:
            if self._lu is None or self._steps_since_jac >= self.jac_every:
                self.J = self._jacobian(t, y, f)
                self._steps_since_jac = 0
            self._lu = lu_factor(np.eye(y.size) - ROSW2_GAMMA * h * self.J)
            self._lu_h = h
            self.nlu += 1
        self._steps_since_jac += 1
        k1 = lu_solve(self._lu, f)
        f2 = self.fun(t + h, y + h * k1)
        k2 = lu_solve(self._lu, f2 - 2.0 * k1)
        return self._advance(y + h * (1.5 * k1 + 0.5 * k2), h)
