"""The one PID law of soft_gripper (MODEL.md M15), used offline and by the node.

Per joint, with error ``e = theta - theta_d``, measured rate ``theta_dot``
and integral ``z = ∫ e dt``::

    u = sat(-K_P e - K_D theta_dot - K_I z),   |u| <= u_max

The derivative acts on the measurement, not the error, so set-point steps
cause no derivative kick (as in the paper).  Options beyond the paper: output
saturation, an integral clamp ``|z| <= i_max``, and anti-windup by
conditional integration (the integral is frozen while the output is
saturated and the error would drive it further into saturation).

:func:`pid_law` and :func:`integral_rate` are the law; the continuous-time
dynamics (``y = [q, q̇, z]``) call them inside the right-hand side, and
:class:`Pid` calls them with an explicit sample time for the controller
node, so both use the same arithmetic.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .params import PidGains


def pid_law(g: PidGains, error: float, rate: float, integral: float):
    """Torque of one joint.

    Returns
    -------
    u : float
        Saturated output, N·m.
    u_unsat : float
        Output before saturation (needed by the anti-windup test).
    """
    u_unsat = -g.kp * error - g.kd * rate - g.ki * integral
    u = min(max(u_unsat, -g.u_max), g.u_max)
    return u, u_unsat


def integral_rate(g: PidGains, error: float, integral: float, u_unsat: float) -> float:
    """dz/dt for one joint: ``e``, or 0 when clamped or when anti-windup blocks."""
    if (integral >= g.i_max and error > 0) or (integral <= -g.i_max and error < 0):
        return 0.0
    if g.anti_windup:
        # u = ... - K_I z: a negative error lowers z and raises u
        if (u_unsat > g.u_max and error < 0) or (u_unsat < -g.u_max and error > 0):
            return 0.0
    return error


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
            lim = np.array([g.i_max for g in gains])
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
            z = min(max(z, -g.i_max), g.i_max)
            self.integral[i] = z
            u[i] = pid_law(g, e, r, z)[0]
        return u
