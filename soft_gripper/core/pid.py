"""The one PID law of soft_gripper (docs/model.md M15), used offline and by the node.

Per joint, with error ``e = theta - theta_d``, measured rate ``theta_dot``
and integral ``z = ∫ e dt``::

    u = sat(-K_P e - K_D theta_dot - K_I z),   |u| <= u_clamp

The derivative acts on the measurement, not the error, so set-point steps
cause no derivative kick (as in the paper).  Options beyond the paper: output
saturation, an integral clamp ``|z| <= i_clamp``, and anti-windup by
conditional integration (the integral is frozen while the output is
saturated and the error would drive it further into saturation).

:func:`pid_output` and :func:`pid_zdot` are the law, written once, by
arithmetic only, so that the same source serves every caller: on floats
(:func:`pid_law`, :func:`integral_rate`, the reference right-hand side and
the controller node's :class:`Pid`) and compiled (the kernels, and through
them the vectorised sample table of
:func:`soft_gripper.core.steppers.sample_block`):
``tools/gen_fast_kernels.py`` copies the source of :data:`COMPILED_LAW` into
``core/generated/fast_kernels.py`` (numba's disk cache then follows a change
of the law, and ``test/test_generated.py`` fails until the kernels are
regenerated).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .params import PidGains


def pid_output(p, d, i, u_clamp, error, rate, integral):
    """The PID output of docs/model.md M15, by arithmetic only.

    ``u = clip(-K_P e - K_D theta_dot - K_I z, -u_clamp, u_clamp)``.  The names are
    :class:`~soft_gripper.core.params.PidGains`' fields (and the ROS parameters').  Scalars
    (plain ``min``/``max``: no numpy overhead in the controller's cycle);
    compiles unchanged with numba, which is how arrays of states get it
    (``pid_torques_batch`` of the generated kernels).

    Parameters
    ----------
    p, d, i, u_clamp : float
        Gains (N·m/rad, N·m·s/rad, N·m/(rad·s)) and output limit (N·m, may be inf).
    error, rate, integral : float
        ``e = theta - theta_d`` (rad), ``theta_dot`` (rad/s), ``z`` (rad·s).

    Returns
    -------
    u, u_unsat
        Saturated output and output before saturation, N·m.
    """
    u_unsat = -p * error - d * rate - i * integral
    return min(max(u_unsat, -u_clamp), u_clamp), u_unsat


def pid_zdot(u_clamp, i_clamp, antiwindup, error, integral, u_unsat):
    """dz/dt of docs/model.md M15 with the clamp and anti-windup, by arithmetic only.

    ``e``, or 0 while the integral is clamped (``|z| >= i_clamp`` and ``e``
    pushing further) or, with anti-windup (nonzero ``antiwindup``), while the
    output is saturated and ``e`` would drive it deeper.  Arithmetic on the
    comparisons only (scalars or arrays; numba).
    """
    clamped = ((integral >= i_clamp) & (error > 0)) | ((integral <= -i_clamp) & (error < 0))
    # u = ... - K_I z: a negative error lowers z and raises u
    winding = ((u_unsat > u_clamp) & (error < 0)) | ((u_unsat < -u_clamp) & (error > 0))
    return error * (1.0 - (clamped | ((antiwindup != 0) & winding)))


def pid_partials(p, d, i, u_clamp, error, u_unsat, zdot):
    """Derivatives of the law, piecewise: (∂u/∂θ, ∂u/∂θ̇, ∂u/∂z, ∂ż/∂θ).

    The output's are zero while it is saturated; ∂ż/∂θ is zero while the
    integration is blocked.  Same conventions as :func:`pid_output`.
    """
    free = (u_unsat <= u_clamp) & (u_unsat >= -u_clamp)
    integrating = 1.0 - ((zdot == 0.0) & (error != 0.0))
    return -p * free, -d * free, -i * free, integrating


#: The functions that ``tools/gen_fast_kernels.py`` copies into the compiled kernels.
COMPILED_LAW = (pid_output, pid_zdot, pid_partials)


def pid_law(g: PidGains, error: float, rate: float, integral: float):
    """Torque of one joint (:func:`pid_output`).

    Returns
    -------
    u : float
        Saturated output, N·m.
    u_unsat : float
        Output before saturation (needed by the anti-windup test).
    """
    u, u_unsat = pid_output(g.p, g.d, g.i, g.u_clamp, error, rate, integral)
    return float(u), float(u_unsat)


def integral_rate(g: PidGains, error: float, integral: float, u_unsat: float) -> float:
    """dz/dt for one joint (:func:`pid_zdot`): ``e``, or 0 when clamped or anti-windup blocks."""
    return float(pid_zdot(g.u_clamp, g.i_clamp, g.antiwindup, error, integral, u_unsat))


class Pid:
    """Discrete PID over ``n`` joints with an explicit sample time.

    Parameters
    ----------
    gains : PidGains or sequence of PidGains
        One set for all joints, or one per joint.
    n : int
        Number of joints.

    Notes
    -----
    ``step`` integrates the error by backward Euler (the integral includes
    the current sample), then evaluates :func:`pid_law`.
    """

    def __init__(self, gains: PidGains | Sequence[PidGains] = PidGains(), n: int = 2):
        self.n = n
        self._gains: tuple[PidGains, ...] = ()
        self.set_gains(gains)
        self.integral = np.zeros(n)

    @property
    def gains(self) -> tuple[PidGains, ...]:
        """Per-joint gains (immutable)."""
        return self._gains

    def set_gains(self, gains: PidGains | Sequence[PidGains]) -> None:
        """Replace the gains; validated (a :class:`PidGains` validates itself)."""
        if isinstance(gains, PidGains):
            gains = (gains,) * self.n
        gains = tuple(gains)
        if len(gains) != self.n or not all(isinstance(g, PidGains) for g in gains):
            raise ValueError(f"need {self.n} PidGains, got {gains!r}")
        self._gains = gains
        # a tighter clamp applies at once
        if hasattr(self, "integral"):
            lim = np.array([g.i_clamp for g in gains])
            self.integral = np.clip(self.integral, -lim, lim)

    def reset(self) -> None:
        """Zero the integral state."""
        self.integral = np.zeros(self.n)

    def step(self, error, rate, dt_s: float) -> np.ndarray:
        """Advance by one sample and return the torques.

        Parameters
        ----------
        error, rate : array_like, shape (n,)
            ``theta - theta_d`` (rad) and ``theta_dot`` (rad/s).
        dt_s : float
            Sample time, s (> 0, finite).

        Returns
        -------
        ndarray, shape (n,)
            Torques, N·m.
        """
        if not (dt_s > 0 and math.isfinite(dt_s)):
            raise ValueError(f"dt_s = {dt_s!r}: the sample time must be positive and finite")
        u = np.empty(self.n)
        for i, g in enumerate(self._gains):
            e, r, z = float(error[i]), float(rate[i]), float(self.integral[i])
            _, u_unsat = pid_law(g, e, r, z)
            z = z + dt_s * integral_rate(g, e, z, u_unsat)
            z = min(max(z, -g.i_clamp), g.i_clamp)
            self.integral[i] = z
            u[i] = pid_law(g, e, r, z)[0]
        return u
