"""What a run produces: the sample table, per-motion summaries, the JSON schema, policies.

:func:`~soft_gripper.core.simulation.simulate` integrates; this module says
what its result holds and how it reads:

* :data:`SAMPLE_COLUMNS`, the layout of the sample table (SI), filled by name
  (:func:`sample_rows`) from an evaluation of the dynamics;
* :class:`SimulationResult` and :class:`MotionSummary` with the documented
  ``simulate --json`` schema (``to_json``);
* :func:`summarise_motions`: settle time, residuals, forces, tension per motion;
* the validity policy applied to a finished run (:func:`apply_tension_policy`:
  the scene's ``validity.tension.policy`` ``warn | stop``).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from . import release as rel
from .dynamics import PinchSystem
from .kinematics import CONSTRAINT_NAMES, COORDINATE_NAMES
from .scene import Scene
from .validity import Diagnosis, SimulationError, friction_ratio, tension_diagnosis, tension_event

#: Joint angles count as settled once they stay within this band around their
#: value at the motion's end (issue #2: 0.01°) ...
SETTLE_TOL_RAD = math.radians(0.01)
#: ... for at least this long before the motion ends; a motion that has not stayed in
#: the band this long has not settled (settle time ``inf``).  Without the dwell the band
#: around the last sample always holds at the last sample, and every motion would
#: "settle" within its hold time.
SETTLE_DWELL_S = 0.2

#: Columns of :attr:`SimulationResult.samples` (SI).
SAMPLE_COLUMNS = (
    "t",
    "x",
    "y",
    "theta",
    "theta1",
    "theta2",
    "dn1",
    "dn2",
    "dt1",
    "dt2",
    "xd",
    "yd",
    "thetad",
    "theta1d",
    "theta2d",
    "theta1_ref",
    "theta2_ref",
    "u1",
    "u2",
    "lam1H",
    "lam2H",
    "lam1N",
    "lam2N",
    "C1H",
    "C2H",
    "R1",
    "R2",
    "Fx_ext",
    "Fy_ext",
    "T",
    "U",
)
_COL = {n: i for i, n in enumerate(SAMPLE_COLUMNS)}


def columns(*names) -> list:
    """Indices of the named :data:`SAMPLE_COLUMNS`."""
    return [_COL[n] for n in names]


#: the velocity columns: the massive coordinates' rates (x, y, θ, θ₁, θ₂)
_VELOCITY_COLUMNS = tuple(n + "d" for n in COORDINATE_NAMES[:5])
_MULTIPLIER_COLUMNS = ("lam1H", "lam2H", "lam1N", "lam2N")


def sample_rows(ts, ev, inputs) -> np.ndarray:
    """Rows of :data:`SAMPLE_COLUMNS` (N, n_columns), filled by column name.

    Parameters
    ----------
    ts : ndarray, shape (N,)
        Sample times, s.
    ev : BatchEvaluation
        The dynamics at the N states (:meth:`PinchSystem.evaluate_batch`).
    inputs : Inputs
        The inputs held over the rows (set-point, external force).
    """
    ts = np.asarray(ts, float)
    out = np.empty((len(ts), len(SAMPLE_COLUMNS)))
    out[:, _COL["t"]] = ts
    out[:, columns(*COORDINATE_NAMES)] = ev.q
    out[:, columns(*_VELOCITY_COLUMNS)] = ev.qd[:, : len(_VELOCITY_COLUMNS)]
    out[:, columns("theta1_ref", "theta2_ref")] = np.asarray(inputs.theta_d, float)[:2]
    out[:, columns("u1", "u2")] = ev.u
    out[:, columns(*_MULTIPLIER_COLUMNS)] = ev.lam
    out[:, columns(*CONSTRAINT_NAMES)] = ev.C
    out[:, columns("Fx_ext", "Fy_ext")] = np.asarray(inputs.force, float)[:2]
    out[:, _COL["T"]] = ev.T
    out[:, _COL["U"]] = ev.U
    return out


def empty_rows() -> np.ndarray:
    """A sample table with no rows."""
    return np.zeros((0, len(SAMPLE_COLUMNS)))


@dataclass
class MotionSummary:
    """One motion's outcome, values at its end unless noted (SI)."""

    index: int
    t_start_s: float
    t_end_s: float
    desired: np.ndarray
    theta: np.ndarray
    pose: np.ndarray
    dn: np.ndarray
    dt: np.ndarray
    settle_time_s: float
    max_constraint_residual: float  # max |C1H|, |C2H|, |R1|, |R2| over the motion, m
    max_holonomic_residual: float
    max_rolling_drift: float
    min_normal_force: float  # smallest λH over the motion, N
    max_friction_ratio: float  # largest |λN|/λH over the motion
    max_cap_edge_angle: float  # rad
    #: a normal force below −tolerance for longer than the scene's tension policy allows
    #: (docs/model.md §9, :class:`~soft_gripper.core.validity.TensionPolicy`)
    tension: bool = False
    tension_duration_s: float = 0.0  # duration of the first such tension, s
    tension_fingertip: Optional[str] = None
    #: the object was released during or before this motion (``on_grasp_loss: release``):
    #: the contact quantities above cover the samples before the release only (NaN: none)
    released: bool = False
    #: ... and lay at rest on the floor at the motion's end
    dropped: bool = False

    @property
    def settled(self) -> bool:
        return math.isfinite(self.settle_time_s)

    def to_json(self) -> dict:
        """The documented ``simulate --json`` motion entry."""
        return (
            {
                "index": self.index,
                "t_end_s": self.t_end_s,
                "desired_deg": [math.degrees(v) for v in self.desired],
                "theta_deg": [math.degrees(v) for v in self.theta],
                "offset_deg": [math.degrees(a - b) for a, b in zip(self.theta, self.desired)],
                "x_m": float(self.pose[0]),
                "y_m": float(self.pose[1]),
                "theta_obj_rad": float(self.pose[2]),
                "dn_m": [float(v) for v in self.dn],
                "dt_m": [float(v) for v in self.dt],
                "settle_time_s": self.settle_time_s if self.settled else None,
                "max_constraint_residual": self.max_constraint_residual,
                "max_holonomic_residual_m": self.max_holonomic_residual,
                "max_rolling_drift_m": self.max_rolling_drift,
                "min_normal_force_N": self.min_normal_force,
                "max_friction_ratio": self.max_friction_ratio,
                "max_cap_edge_angle_deg": math.degrees(self.max_cap_edge_angle),
                "tension": self.tension,
                "tension_duration_s": self.tension_duration_s,
                "tension_fingertip": self.tension_fingertip,
                "released": self.released,
                "dropped": self.dropped,
            }
            if not self.released
            else _released_json(self)
        )


@dataclass
class SimulationResult:
    """Samples and summaries of a run.

    Attributes
    ----------
    samples : ndarray, shape (n_samples, len(SAMPLE_COLUMNS))
    final_state : ndarray, shape (ny,)
    motions : list of MotionSummary
    """

    scene: Scene
    system: PinchSystem
    integrator: str
    samples: np.ndarray
    final_state: np.ndarray
    motions: list
    wall_time_s: float
    nfev: int
    njev: int
    nlu: int
    steps: int
    diagnosis: Optional[Diagnosis] = None
    settings: dict = field(default_factory=dict)
    #: when, why and at which motion the object was released (``on_grasp_loss: release``)
    release: Optional[rel.ReleaseRecord] = None

    def column(self, name: str) -> np.ndarray:
        return self.samples[:, SAMPLE_COLUMNS.index(name)]

    @property
    def sim_time_s(self) -> float:
        return float(self.samples[-1, 0]) if len(self.samples) else 0.0

    def to_json(self) -> dict:
        """The documented ``simulate --json`` schema."""
        return {
            "scene": self.scene.name,
            "integrator": self.integrator,
            "jacobian": self.settings.get("jacobian"),
            "settings": self.settings,
            "wall_time_s": self.wall_time_s,
            "sim_time_s": self.sim_time_s,
            "nfev": self.nfev,
            "njev": self.njev,
            "nlu": self.nlu,
            "steps": self.steps,
            "state_size": self.system.ny,
            "coordinates": list(self.system.coordinate_names),
            "motions": [m.to_json() for m in self.motions],
            "diagnosis": None if self.diagnosis is None else self.diagnosis.to_json(),
            "release": None if self.release is None else self.release.to_json(),
        }


def finish_result(
    scene, system, name, blocks, y, counters, t_wall, diag, settings, release=None
) -> SimulationResult:
    """The :class:`SimulationResult` of the sample blocks so far (wall time from ``t_wall``;
    ``release``: the :class:`~soft_gripper.core.release.ReleaseRecord`, if any)."""
    wall = time.perf_counter() - t_wall
    S = np.vstack(blocks) if blocks else empty_rows()
    motions = summarise_motions(scene, S, release) if len(S) else []
    return SimulationResult(
        scene,
        system,
        name,
        S,
        np.array(y, float),
        motions,
        wall,
        counters["nfev"],
        counters["njev"],
        counters["nlu"],
        counters["steps"],
        diag,
        settings,
        release,
    )


def apply_tension_policy(result: SimulationResult) -> SimulationResult:
    """Stop a finished run at its first tension where the scene's policy is ``stop``.

    The motions are flagged by :func:`summarise_motions` under either policy; with
    ``stop`` the run ends (``SimulationError``, quantity ``"tension"``) at the sample
    where the tension outlasted ``min_duration_s``, with the samples up to it as the
    partial result (the integration is deterministic, so those are the samples a run
    stopped there would have).
    """
    policy = result.scene.tension
    if policy.policy != "stop" or not any(m.tension for m in result.motions):
        return result
    S = result.samples
    ev = tension_event(
        S[:, 0], S[:, columns("lam1H", "lam2H")], policy, _sample_interval(result.scene, S)
    )
    diag = tension_diagnosis(ev, policy)
    keep = S[:, 0] <= ev.t_report_s + 1e-12
    result.samples = S[keep]
    result.motions = summarise_motions(result.scene, result.samples)
    result.diagnosis = diag
    raise SimulationError(diag, result)


def _sample_interval(scene, S) -> float:
    return float(np.median(np.diff(S[:, 0]))) if len(S) > 1 else 1.0 / scene.sample_rate_hz


def summarise_motions(scene: Scene, S: np.ndarray, release=None) -> list:
    """Per-motion summaries from the sample table (motions cut short are included).

    With a ``release`` (:class:`~soft_gripper.core.release.ReleaseRecord`) the
    contact quantities cover the samples up to it; the pose is the object's.
    """
    col = _COL
    out = []
    starts = scene.motion_starts()
    a = scene.gripper.a
    dt_sample = _sample_interval(scene, S)
    for k, m in enumerate(scene.motions):
        t0, t1 = starts[k], starts[k] + m.duration_s
        sel = (S[:, 0] >= t0 - 1e-12) & (S[:, 0] <= t1 + 1e-12)
        if not np.any(sel):
            break
        W = S[sel]
        end = W[-1]
        after = rel.released_sample_mask(W, release)
        th = W[:, [col["theta1"], col["theta2"]]]
        far = np.any(np.abs(th - th[-1]) > SETTLE_TOL_RAD, axis=1)
        # settled at the first sample after the last one outside the band, if the band
        # then held for the dwell (a motion cut short by a stop has not settled)
        t_in = float(W[np.flatnonzero(far)[-1] + 1, 0]) if np.any(far) else float(W[0, 0])
        done = end[0] >= t1 - 1e-9 and end[0] - t_in >= SETTLE_DWELL_S - 1e-9
        settle = t_in - float(t0) if done else math.inf
        # the contact quantities: over the samples while the object is held
        Wc = W[~after] if not after.all() else np.full((1, W.shape[1]), np.nan)
        C = np.abs(Wc[:, [col["C1H"], col["C2H"], col["R1"], col["R2"]]])
        lamH = Wc[:, [col["lam1H"], col["lam2H"]]]
        lamN = Wc[:, [col["lam1N"], col["lam2N"]]]
        ratio = friction_ratio(lamH, lamN) if not after.all() else np.full(2, np.nan)
        thp = np.stack(
            [
                Wc[:, col["theta1"]] - Wc[:, col["theta"]],
                Wc[:, col["theta2"]] + Wc[:, col["theta"]],
            ],
            1,
        )
        dn = np.clip(Wc[:, [col["dn1"], col["dn2"]]], 0, None)
        cap = np.abs(thp) + np.arccos(np.clip(1 - dn / a, -1, 1))
        ev = tension_event(Wc[:, 0], lamH, scene.tension, dt_sample) if not after.all() else None
        out.append(
            MotionSummary(
                k + 1,
                float(t0),
                float(end[0]),
                np.array(m.theta_d),
                end[[col["theta1"], col["theta2"]]],
                end[[col["x"], col["y"], col["theta"]]],
                end[[col["dn1"], col["dn2"]]],
                end[[col["dt1"], col["dt2"]]],
                settle,
                float(C.max()),
                float(C[:, :2].max()),
                float(C[:, 2:].max()),
                float(lamH.min()),
                float(ratio.max()),
                float(cap.max()),
                ev is not None,
                0.0 if ev is None else ev.duration_s,
                None if ev is None else ev.fingertip,
                released=bool(after.any() or (release is not None and release.t_s <= t0)),
                dropped=bool(release is not None and end[0] >= release.landing_time_s - 1e-12),
            )
        )
    return out


def _released_json(m: MotionSummary) -> dict:
    """The JSON entry of a motion with the object released: the fingers, the object's
    pose, ``dropped``; the contact quantities of the held part (null: none)."""

    def num(v):
        return None if v is None or not math.isfinite(v) else float(v)

    held = MotionSummary.to_json(dataclasses.replace(m, released=False))
    for key in ("dn_m", "dt_m"):
        held[key] = [None, None]
    for key in (
        "max_constraint_residual",
        "max_holonomic_residual_m",
        "max_rolling_drift_m",
        "min_normal_force_N",
        "max_friction_ratio",
        "max_cap_edge_angle_deg",
    ):
        held[key] = num(held[key])
    held.update(released=True, dropped=m.dropped)
    return held
