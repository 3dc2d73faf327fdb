"""Linear stability limits of the explicit fixed-step methods (Hairer–Wanner II, §IV.2).

An explicit Runge–Kutta method with stability function ``R(z)`` is stable on
the linearised pinch when ``|R(h λ)| ≤ 1`` for every eigenvalue λ of the
right-hand side's Jacobian with Re λ < 0.  The pinch's stiff eigenvalues
(near −α, −β and −K_D/I_f, docs/model.md §5) bound the step far below the
motion's own time scales; :func:`explicit_step_limit` computes that bound
from the spectrum so that a run with a larger step is refused before it
starts, with the reason, instead of returning silently wrong numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Stability polynomials R(z) of the explicit methods, by integrator name.
STABILITY_FUNCTIONS = {
    "rk4": lambda z: 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24,
}
#: Eigenvalues with Re λ above −this·|λ|max are physical slow or neutral modes
#: (rigid motion along the constraints, the PID integrator) and not a step limit.
SLOW_MODE_FRACTION = 1e-9


@dataclass(frozen=True)
class StepLimit:
    """The largest stable step of an explicit method at one state.

    Attributes
    ----------
    method : str
    h_max_s : float
        Largest step with ``|R(h λ)| ≤ 1`` for every stiff eigenvalue, s.
    limiting_eigenvalue : complex
        The eigenvalue (1/s) that sets it.
    stiffness_ratio : float
        max |Re λ| / min |Re λ| over the decaying modes.
    """

    method: str
    h_max_s: float
    limiting_eigenvalue: complex
    stiffness_ratio: float

    def explain(self, step_s: float) -> str:
        lam = self.limiting_eigenvalue
        return (
            f"{self.method} at step {step_s:.3e} s is beyond its linear stability limit "
            f"h_max = {self.h_max_s:.3e} s on this scene: the Jacobian's eigenvalue "
            f"{lam.real:.4g}{lam.imag:+.4g}j 1/s (stiffness ratio {self.stiffness_ratio:.2e}) "
            f"needs |R(h*lambda)| <= 1; use a step below {self.h_max_s:.3e} s or an implicit "
            f"method (rosenbrock_w2, radau, bdf)"
        )


def _h_max_for(R, lam: complex) -> float:
    """sup{h > 0 : |R(s λ)| ≤ 1 for all 0 < s ≤ h}, by a scan and bisection."""
    r = abs(lam)
    hs = np.linspace(1e-3, 8.0, 4000) / r  # explicit regions lie within |z| < 8
    bad = np.abs(R(hs * lam)) > 1.0 + 1e-12
    if not bad.any():
        return float(hs[-1])
    k = int(np.argmax(bad))
    lo, hi = (hs[k - 1] if k else 0.0), hs[k]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if abs(R(mid * lam)) > 1.0 + 1e-12:
            hi = mid
        else:
            lo = mid
    return float(lo)


def explicit_step_limit(method: str, jac: np.ndarray) -> StepLimit:
    """Largest stable step of ``method`` for the Jacobian ``jac`` (ny, ny).

    Raises
    ------
    KeyError
        ``method`` is not an explicit fixed-step method.
    """
    R = STABILITY_FUNCTIONS[method]
    ev = np.linalg.eigvals(jac)
    scale = np.abs(ev).max()
    stiff = ev[ev.real < -SLOW_MODE_FRACTION * scale]
    if stiff.size == 0:
        return StepLimit(method, math.inf, 0j, 1.0)
    limits = np.array([_h_max_for(R, lam) for lam in stiff])
    k = int(np.argmin(limits))
    re = np.abs(stiff.real)
    return StepLimit(method, float(limits[k]), complex(stiff[k]), float(re.max() / re.min()))
