"""The model's validity region (docs/model.md §9) and the diagnosis when a run leaves it.

Checked after every accepted integrator step:

* every state entry finite;
* contact: ``dn_i >= −delta_c`` (contact lost below);
* the flattened cap stays on the hemisphere: ``dn_i < a`` and
  ``|theta_p_i| + arccos(1 − dn_i/a) < 90°``.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Optional

import numpy as np

from .fingertip import cap_edge_angle
from .kinematics import DN1, DN2, TH, TH1, TH2
from .params import GripperParams

FINGERTIPS = ("right", "left")


@dataclass(frozen=True)
class Diagnosis:
    """Why a run stopped: what left which limit, when.

    Attributes
    ----------
    time_s : float
        Simulated time of the offending state, s.
    quantity : str
        ``"state"``, ``"dn"``, ``"cap_edge_angle"``, ``"integrator"``, ...
    fingertip : str or None
        ``"right"``/``"left"`` where one fingertip is concerned.
    value, limit : float or None
        The offending value and the limit it crossed (SI).
    message : str
        A sentence for the user.
    """

    time_s: float
    quantity: str
    fingertip: Optional[str]
    value: Optional[float]
    limit: Optional[float]
    message: str

    def to_json(self) -> dict:
        return asdict(self)

    def __str__(self) -> str:
        return f"t = {self.time_s:.6f} s: {self.message}"


class SimulationError(RuntimeError):
    """A run stopped outside the model's validity or by integrator failure.

    Attributes
    ----------
    diagnosis : Diagnosis
    partial : object
        What was computed up to the stop (a ``SimulationResult``), or None.
    """

    def __init__(self, diagnosis: Diagnosis, partial=None):
        self.diagnosis = diagnosis
        self.partial = partial
        super().__init__(str(diagnosis))


class StepSizeRefused(SimulationError, ValueError):
    """An explicit method's step is beyond its linear stability limit (refused input).

    A :class:`SimulationError` whose diagnosis has quantity ``"step_size"``
    (value: the step asked for, limit: the largest stable step, both s; the
    message: the stiffness estimate, the limiting eigenvalue and the time), and
    also a :class:`ValueError`, so that callers treating bad settings as
    refused input (the CLI: exit code 2) do so without a special case.
    """


def check_state(p: GripperParams, t: float, q9, y) -> Optional[Diagnosis]:
    """The first validity violation at (t, state), or None.

    Parameters
    ----------
    q9 : sequence of 9 floats
        Full coordinates.
    y : ndarray
        The integrated state (checked for finiteness as a whole).
    """
    if not np.all(np.isfinite(y)):
        bad = int(np.flatnonzero(~np.isfinite(y))[0])
        return Diagnosis(t, "state", None, float(y[bad]), None,
                         f"state entry {bad} is {y[bad]} (not finite): the integration "
                         f"diverged")
    thp = (q9[TH1] - q9[TH], q9[TH2] + q9[TH])
    for i, dn in enumerate((q9[DN1], q9[DN2])):
        tip = FINGERTIPS[i]
        if dn < -p.delta_c:
            return Diagnosis(t, "dn", tip, dn, -p.delta_c,
                             f"contact lost at the {tip} fingertip: dn = {dn:.4e} m < "
                             f"-delta_c = {-p.delta_c:.1e} m")
        if dn >= p.a:
            return Diagnosis(t, "dn", tip, dn, p.a,
                             f"{tip} fingertip deformation dn = {dn:.4e} m reached the "
                             f"radius a = {p.a} m")
        cap = float(cap_edge_angle(dn, thp[i], p.a))
        if cap >= 0.5 * math.pi:
            return Diagnosis(t, "cap_edge_angle", tip, cap, 0.5 * math.pi,
                             f"{tip} fingertip |theta_p| + arccos(1 - dn/a) = "
                             f"{math.degrees(cap):.3f} deg reached 90 deg "
                             f"(theta_p = {math.degrees(thp[i]):.3f} deg, dn = {dn:.4e} m): "
                             f"the closed forms of (M5) no longer hold")
    return None
