"""The prescribed joint motion (``finger_dynamics: false``): minimum-jerk ramps, written once.

Motion k of a schedule starts at ``t_k`` a ramp of ``T = min(ramp_s, hold_k)`` from the
previous set-point ``θ_from`` (the initial joint angles for the first motion) to its own
``θ_to``, then holds it.  With ``s = (t − t_k) / T`` and ``Δ = θ_to − θ_from``::

    p(s)   = 10 s³ − 15 s⁴ + 6 s⁵                 (0 ≤ s ≤ 1; p = 1 for s > 1)
    θ(t)   = θ_from + Δ p(s)
    θ̇(t)   = Δ p′(s) / T,     p′  = 30 s² − 60 s³ + 30 s⁴
    θ̈(t)   = Δ p″(s) / T²,    p″  = 60 s − 180 s² + 120 s³
    θ⃛(t)   = Δ p‴(s) / T³,    p‴  = 60 − 360 s + 360 s²

Position, velocity and acceleration are continuous (θ̇ = θ̈ = 0 at both ends of the
ramp); the jerk jumps by ±60 Δ / T³ at both ends.  The ramp's start is a motion start, so
a segment break of :func:`~soft_gripper.core.simulation.simulate`; its end lies inside a
segment, where the right-hand side (which depends on θ̈) has a kink in time only.

:func:`min_jerk_ramp` is the law, by arithmetic only, so that the same source serves
every caller: :meth:`JointSchedule.__call__` (the reference right-hand side through
:meth:`Scene.joint_motion <soft_gripper.core.scene.Scene.joint_motion>`, the sample table)
and the compiled Rodas4 kernels: ``tools/gen_fast_kernels.py`` copies the source of
:data:`COMPILED_LAW` into ``core/generated/fast_kernels.py`` (``test/test_generated.py``
fails until the kernels are regenerated after a change here).  The jerk is what the
kernels need for ∂f/∂t (the chain rule through θ, θ̇, θ̈).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def min_jerk_ramp(t, t_start, ramp_s, start, goal):
    """One joint's minimum-jerk ramp at time ``t``, by arithmetic only.

    Parameters
    ----------
    t, t_start, ramp_s : float
        Time, start of the ramp and its duration T (s); ``ramp_s <= 0`` is a step
        (the goal is held from ``t_start`` on).
    start, goal : float
        Joint angle at the start and at the end of the ramp (rad).

    Returns
    -------
    theta, omega, acc, jerk : float
        θ (rad), θ̇ (rad/s), θ̈ (rad/s²) and θ⃛ (rad/s³) (module docstring); the hold
        value and zeros from ``t_start + ramp_s`` on, the start value's ramp for
        ``t < t_start`` clamped to s = 0.
    """
    s = (t - t_start) / ramp_s if ramp_s > 0.0 else 1.0
    if s >= 1.0:
        return goal, 0.0, 0.0, 0.0
    s = max(s, 0.0)
    d = goal - start
    T = ramp_s
    p = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
    dp = s * s * (30.0 - 60.0 * s + 30.0 * s * s) / T
    ddp = s * (60.0 - 180.0 * s + 120.0 * s * s) / (T * T)
    dddp = (60.0 - 360.0 * s + 360.0 * s * s) / (T * T * T)
    return start + d * p, d * dp, d * ddp, d * dddp


#: what ``tools/gen_fast_kernels.py`` copies into the compiled kernels
COMPILED_LAW = (min_jerk_ramp,)

#: length of :meth:`JointSchedule.ramp_vector`: [enabled, t_start, T, from1, from2, to1, to2]
RAMP_VECTOR_SIZE = 7


@dataclass(frozen=True)
class JointSchedule:
    """A schedule's prescribed joint motion: one minimum-jerk ramp per motion.

    Attributes
    ----------
    t_start : ndarray, shape (n,)
        Start of each motion (s), increasing.
    ramp_s : ndarray, shape (n,)
        Ramp time of each motion, ``min(ramp_s, hold)`` (s).
    start, goal : ndarray, shape (n, 2)
        Joint angles at each ramp's start and end (rad).
    """

    t_start: np.ndarray
    ramp_s: np.ndarray
    start: np.ndarray
    goal: np.ndarray

    def motion_index(self, t: float) -> int:
        """Index of the motion active at ``t`` (a motion starting at t is active)."""
        k = int(np.searchsorted(self.t_start, t, side="right") - 1)
        return min(max(k, 0), len(self.t_start) - 1)

    def __call__(self, t: float):
        """``(θ1, θ2, θ̇1, θ̇2, θ̈1, θ̈2)`` at ``t`` (rad, rad/s, rad/s²)."""
        k = self.motion_index(t)
        out = [
            min_jerk_ramp(t, self.t_start[k], self.ramp_s[k], self.start[k, i], self.goal[k, i])
            for i in range(2)
        ]
        return (
            float(out[0][0]),
            float(out[1][0]),
            float(out[0][1]),
            float(out[1][1]),
            float(out[0][2]),
            float(out[1][2]),
        )

    def ramp_vector(self, t: float) -> np.ndarray:
        """The compiled kernels' description (7,) of the ramp of the motion active at ``t``.

        ``[1, t_start, T, from1, from2, to1, to2]``; a vector of zeros (first entry 0)
        means no prescribed motion (dynamic fingers).
        """
        k = self.motion_index(t)
        return np.array([1.0, self.t_start[k], self.ramp_s[k], *self.start[k], *self.goal[k]])


__all__ = ["COMPILED_LAW", "JointSchedule", "RAMP_VECTOR_SIZE", "min_jerk_ramp"]
