"""The DC-motor joint law of ``dc_motor_driver`` and of the CiA 402 drive emulator.

Per joint a DC motor with its gearbox and load lumped into a joint-side
inertia J and a viscous friction b, first order in speed::

    J dω/dt = τ − b ω,      dθ/dt = ω

integrated exactly over a step of length T with the torque held (zero-order
hold): with a = exp(−b T / J) and ω∞ = τ / b,
ω⁺ = ω∞ + (ω − ω∞) a and θ⁺ = θ + ω∞ T + (ω − ω∞)(1 − a) J / b.
"""

from __future__ import annotations

import math

import numpy as np


def dc_motor_step(q, w, torque, dt_s: float, inertia: float, damping: float):
    """One exact zero-order-hold step of the law above.

    Parameters
    ----------
    q, w, torque : array_like, shape (n,)
        Joint angles (rad), speeds (rad/s) and held torques (N·m).
    dt_s : float
        Step, s (≥ 0).
    inertia, damping : float
        J (kg·m²) and b (N·m·s/rad), both > 0.

    Returns
    -------
    (q, w) : tuple of ndarray, shape (n,)
    """
    a = math.exp(-damping * dt_s / inertia)
    w_inf = np.asarray(torque, dtype=np.float64) / damping
    dw = np.asarray(w, dtype=np.float64) - w_inf
    q_new = np.asarray(q, dtype=np.float64) + w_inf * dt_s + dw * (1.0 - a) * inertia / damping
    return q_new, w_inf + dw * a
