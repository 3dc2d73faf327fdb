"""After a grasp loss: the fingers alone under the controller, the object a free body.

When the grasp fails (:func:`~soft_gripper.core.validity.is_grasp_loss`) and the
scene's policy is ``validity.on_grasp_loss: release``, the run switches to a
smaller effect set and state (docs/model.md, "Release"):

* the **object** is a free rigid body under the scene's gravity (``effects.gravity``)
  with its velocity at release, translation and rotation: the ballistic closed form
  (:func:`ballistic`), until its centre reaches the floor height; then it rests
  there (``dropped``).  No re-contact: a released object never comes back into
  the pads.
* the **fingers** carry no object load: ``I_f θ̈_i = u_i (+ joint friction)`` with the joint torque
  of the scene's controller -- the PID law of :mod:`~soft_gripper.core.pid`
  (M15, with its integral state) or the motion's constant torque -- and
  ``I_f`` the finger's inertia about its joint (the actuator's reflected inertia
  lumped in, as in the grasp).  Prescribed fingers (``finger_dynamics: false``)
  follow their schedule.

The finger loop with PID is integrated by scipy's Radau (its spectrum has the
same stiff −K_D/I_f as the grasp) at the scene's tolerance; the constant-torque
finger has the exact step :func:`constant_torque_step`, which the simulated
hardware uses between periods.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .joint_friction import joint_friction
from .kinematics import TH, TH1, TH2, X, Y
from .pid import integral_rate, pid_law
from .validity import DEFAULT_FLOOR_DROP_M, Diagnosis, SimulationError


@dataclass(frozen=True)
class FreeBody:
    """The released object's state at release (world frame, SI).

    Attributes
    ----------
    t_s : float
        Release time, s.
    pose : tuple (x, y, theta)
        m, m, rad.
    velocity : tuple (xd, yd, thetad)
        m/s, m/s, rad/s.
    g : float
        Gravitational acceleration acting on it, m/s² (0 without ``gravity``).
    floor_y_m : float
        The floor's height: the object rests once its centre gets there, m.
    """

    t_s: float
    pose: tuple
    velocity: tuple
    g: float
    floor_y_m: float

    @property
    def landing_time_s(self) -> float:
        """When the centre reaches the floor (inf: never), s.

        The positive root of ``y0 + vy τ − g τ²/2 = floor``.
        """
        y0, vy, g = self.pose[1], self.velocity[1], self.g
        h = y0 - self.floor_y_m
        if h <= 0:
            return self.t_s
        if g > 0:
            return self.t_s + (vy + math.sqrt(vy * vy + 2.0 * g * h)) / g
        return self.t_s + (h / -vy if vy < 0 else math.inf)


def ballistic(body: FreeBody, t):
    """Pose and velocity of the released object at times ``t`` (closed form).

    Parameters
    ----------
    body : FreeBody
    t : ndarray, shape (n,)
        Times >= ``body.t_s``, s.

    Returns
    -------
    pose, velocity : ndarray, shape (n, 3)
        (x, y, theta) in m, m, rad and their rates; at rest on the floor after
        :attr:`FreeBody.landing_time_s`.
    landed : ndarray of bool, shape (n,)
    """
    t = np.asarray(t, float)
    t_land = body.landing_time_s
    landed = t >= t_land
    tau = np.minimum(t, t_land) - body.t_s
    (x0, y0, th0), (vx, vy, w) = body.pose, body.velocity
    pose = np.stack([x0 + vx * tau, y0 + vy * tau - 0.5 * body.g * tau * tau, th0 + w * tau], 1)
    vel = np.stack([np.full_like(tau, vx), vy - body.g * tau, np.full_like(tau, w)], 1)
    vel[landed] = 0.0
    if math.isfinite(t_land):
        pose[landed, 1] = body.floor_y_m  # the root, without its rounding
    return pose, vel, landed


def constant_torque_step(theta, omega, torque, dt_s: float, inertia: float):
    """Exact step of a finger without load under a held torque: ``I θ̈ = τ``.

    Parameters
    ----------
    theta, omega, torque : array_like, shape (n,)
        rad, rad/s, N·m.
    dt_s : float
        s (>= 0).
    inertia : float
        kg·m² (> 0).

    Returns
    -------
    (theta, omega) : tuple of ndarray, shape (n,)
    """
    acc = np.asarray(torque, float) / inertia
    omega = np.asarray(omega, float)
    return np.asarray(theta, float) + omega * dt_s + 0.5 * acc * dt_s * dt_s, omega + acc * dt_s


def held_torque_step(theta, omega, torque, dt_s: float, params):
    """A step of the unloaded fingers under a held torque, with the joint friction (M10′).

    :func:`constant_torque_step` (exact) without friction; with it, each joint's
    ``I_f θ̈ = τ + τ_f(θ̇)`` integrated by Radau at rtol 1e-10 (the friction's
    ``τ_c / v_eps`` is as stiff as the grasp's ``K_D / I_f``).

    Parameters
    ----------
    theta, omega, torque : array_like, shape (2,)
        rad, rad/s, N·m.
    dt_s : float
        s (>= 0).
    params : GripperParams
        ``I_f`` and the friction ``b_joint``, ``tau_c``, ``v_eps``.

    Returns
    -------
    (theta, omega) : tuple of ndarray, shape (2,)
    """
    p = params
    if not p.has_joint_friction or dt_s <= 0.0:
        return constant_torque_step(theta, omega, torque, dt_s, p.I_f)
    from scipy.integrate import solve_ivp

    tq = np.asarray(torque, float)

    def rhs(t, x):
        return np.concatenate(
            [x[2:], (tq + joint_friction(p.b_joint, p.tau_c, p.v_eps, x[2:])[0]) / p.I_f]
        )

    x0 = np.concatenate([np.asarray(theta, float), np.asarray(omega, float)])
    sol = solve_ivp(rhs, (0.0, dt_s), x0, method="Radau", rtol=1e-10, atol=1e-12)
    return sol.y[:2, -1].copy(), sol.y[2:, -1].copy()


@dataclass(frozen=True)
class ReleaseRecord:
    """When, why and at which motion the object was released (offline run).

    Attributes
    ----------
    t_s : float
        Release time, s.
    motion : int
        1-based index of the motion during which it happened.
    cause : Diagnosis
        The grasp loss (quantity, fingertip, value, limit, message).
    landing_time_s : float
        When the object reaches the floor and rests (it may be after the run's end; inf:
        never, without gravity and not moving down), s.
    floor_y_m : float
        The floor's height, m.
    pose, velocity : tuple (3,)
        The object's (x, y, theta) and rates at release (m, rad; m/s, rad/s).
    joints, joint_rates : tuple (2,)
        The fingers' angles and rates at release (rad, rad/s).
    """

    t_s: float
    motion: int
    cause: Diagnosis
    landing_time_s: float
    floor_y_m: float
    pose: tuple = (0.0, 0.0, 0.0)
    velocity: tuple = (0.0, 0.0, 0.0)
    joints: tuple = (0.0, 0.0)
    joint_rates: tuple = (0.0, 0.0)

    def to_json(self) -> dict:
        from .validity import grasp_loss_cause

        return {
            "t_s": self.t_s,
            "motion": self.motion,
            "cause": grasp_loss_cause(self.cause),
            "diagnosis": self.cause.to_json(),
            "floor_y_m": self.floor_y_m,
            "pose": list(self.pose),
            "velocity": list(self.velocity),
            "joints_rad": list(self.joints),
            "joint_rates_rad_s": list(self.joint_rates),
            "landing_time_s": (self.landing_time_s if math.isfinite(self.landing_time_s) else None),
        }


def floor_height(scene) -> float:
    """The scene's floor (``validity.floor_y_m``), or :data:`DEFAULT_FLOOR_DROP_M`
    below the object's held start, m."""
    f = scene.grasp_loss.floor_y_m
    return float(scene.initial_pose[1]) - DEFAULT_FLOOR_DROP_M if f is None else float(f)


class ReleasedRun:
    """The run after a release: the fingers alone, the object ballistic.

    Parameters
    ----------
    system : PinchSystem
        The grasp's system (its parameters, effects and gains).
    t_s : float
        Release time, s.
    q9, qd9 : sequence of 9 floats
        Full coordinates and velocities at release.
    z : sequence of 2 floats
        PID integrals at release (rad·s; zeros without PID).
    floor_y_m : float
    rtol : float
        Tolerance of the finger loop's integration.
    """

    def __init__(self, system, t_s, q9, qd9, z, floor_y_m, rtol=1e-6):
        p, eff = system.params, system.effects
        self.system, self.rtol = system, float(rtol)
        self.body = FreeBody(
            float(t_s),
            (float(q9[X]), float(q9[Y]), float(q9[TH])),
            (float(qd9[X]), float(qd9[Y]), float(qd9[TH])),
            p.g if eff.gravity else 0.0,
            float(floor_y_m),
        )
        self.t = float(t_s)
        #: finger state (θ1, θ2, θ̇1, θ̇2, z1, z2)
        self.fingers = np.array([q9[TH1], q9[TH2], qd9[TH1], qd9[TH2], z[0], z[1]], float)

    # ------------------------------------------------------------------ fingers
    def torques(self, x, inputs):
        """Joint torques (2,) and PID integral rates (2,) of finger state ``x`` (no load)."""
        eff, g = self.system.effects, self.system.gains
        if eff.controller != "pid":
            return np.asarray(inputs.torque, float), np.zeros(2)
        u, zd = np.empty(2), np.empty(2)
        for i in range(2):
            e = float(x[i]) - float(inputs.theta_d[i])
            u[i], u_unsat = pid_law(g, e, float(x[2 + i]), float(x[4 + i]))
            zd[i] = integral_rate(g, e, float(x[4 + i]), u_unsat)
        return u, zd

    def finger_rhs(self, t, x, inputs):
        """d/dt of the finger state: ``I_f θ̈ = u + τ_f(θ̇)`` (no object load; τ_f the
        joint friction of docs/model.md M10′, zero by default)."""
        u, zd = self.torques(x, inputs)
        p = self.system.params
        if p.has_joint_friction:
            u = u + joint_friction(p.b_joint, p.tau_c, p.v_eps, np.asarray(x[2:4], float))[0]
        return np.concatenate([x[2:4], u / p.I_f, zd])

    def _fingers_over(self, t0, t1, inputs, ts):
        """Finger states at ``ts`` (n, 6) over [t0, t1]; the state at t1 kept."""
        if not self.system.effects.finger_dynamics:
            X6 = np.array([[*inputs.joint_motion(float(t))[:4], 0.0, 0.0] for t in ts])
            self.fingers = np.array([*inputs.joint_motion(float(t1))[:4], 0.0, 0.0])
            return X6.reshape(len(ts), 6)
        if t1 <= t0:
            return np.tile(self.fingers, (len(ts), 1))
        # imported here: a run that never releases (and `simulate` with the compiled default
        # integrator) starts without scipy.integrate (docs/startup.md)
        from scipy.integrate import solve_ivp

        sol = solve_ivp(
            self.finger_rhs,
            (t0, t1),
            self.fingers,
            method="Radau",
            rtol=self.rtol,
            atol=self.rtol * 1e-3,
            dense_output=True,
            args=(inputs,),
        )
        if sol.status != 0:
            raise SimulationError(
                Diagnosis(
                    float(t0),
                    "integrator",
                    None,
                    None,
                    None,
                    f"the released fingers' integration (radau) failed between t = {t0:.6f} s "
                    f"and {t1:.6f} s: try a looser rtol than {self.rtol:g}",
                )
            )
        self.fingers = sol.y[:, -1].copy()
        return sol.sol(ts).T.reshape(len(ts), 6) if len(ts) else np.zeros((0, 6))

    # ------------------------------------------------------------------ samples
    def run(self, t1, inputs, ts, columns) -> np.ndarray:
        """Advance to ``t1`` with ``inputs`` held; sample rows at ``ts`` (in order).

        Parameters
        ----------
        columns : sequence of str
            The sample columns (:data:`~soft_gripper.core.simulation.SAMPLE_COLUMNS`):
            deformations and constraint values are NaN (no contact), contact forces 0.
        """
        ts = np.asarray(ts, float)
        F = self._fingers_over(self.t, float(t1), inputs, ts)
        self.t = float(t1)
        return self.rows(ts, F, inputs, columns)

    def rows(self, ts, F, inputs, columns) -> np.ndarray:
        """Sample rows at ``ts`` of finger states ``F`` (n, 6) and the ballistic object."""
        p = self.system.params
        pose, vel, _ = ballistic(self.body, ts)
        u = np.array([self.torques(x, inputs)[0] for x in F]).reshape(len(ts), 2)
        col = {n: i for i, n in enumerate(columns)}
        out = np.full((len(ts), len(columns)), np.nan)
        out[:, col["t"]] = ts
        for k, n in enumerate(("x", "y", "theta")):
            out[:, col[n]] = pose[:, k]
            out[:, col[n + "d"]] = vel[:, k]
        out[:, col["theta1"]], out[:, col["theta2"]] = F[:, 0], F[:, 1]
        out[:, col["theta1d"]], out[:, col["theta2d"]] = F[:, 2], F[:, 3]
        out[:, col["theta1_ref"]], out[:, col["theta2_ref"]] = inputs.theta_d
        out[:, col["u1"]], out[:, col["u2"]] = u[:, 0], u[:, 1]
        for n in ("lam1H", "lam2H", "lam1N", "lam2N"):
            out[:, col[n]] = 0.0
        out[:, col["Fx_ext"]], out[:, col["Fy_ext"]] = inputs.force
        qd9 = np.zeros((9, len(ts)))
        qd9[[X, Y, TH, TH1, TH2]] = np.c_[vel, F[:, 2:4]].T
        out[:, col["T"]] = self.system.kinetic(qd9)
        out[:, col["U"]] = p.m * self.body.g * pose[:, 1]  # no pads: the weight only
        return out

    def record(self, cause: Diagnosis, motion: int) -> ReleaseRecord:
        b = self.body
        return ReleaseRecord(
            b.t_s,
            int(motion),
            cause,
            b.landing_time_s,
            b.floor_y_m,
            b.pose,
            b.velocity,
            tuple(float(v) for v in self.fingers[:2]),
            tuple(float(v) for v in self.fingers[2:4]),
        )


def release_state(system, t, y, inputs) -> tuple:
    """(q9, qd9, z) of the grasp's state ``y`` at ``t``: what :class:`ReleasedRun` starts from."""
    q9, qd9, _ = system.full(t, y, inputs)
    z = np.asarray(y[2 * system.nq :], float) if system.nz else np.zeros(2)
    return q9, qd9, z


def motion_at(scene, t: float) -> int:
    """1-based index of the motion running at time ``t``."""
    starts = scene.motion_starts()
    return int(np.clip(np.searchsorted(starts, t + 1e-12, side="right"), 1, len(starts)))


def released_sample_mask(S: np.ndarray, release: Optional[ReleaseRecord]) -> np.ndarray:
    """Rows of the sample table taken after the release (all False without one)."""
    if release is None:
        return np.zeros(len(S), bool)
    return S[:, 0] > release.t_s + 1e-12


def sample_loss(scene, columns, S_piece, S_before, dt_sample) -> Optional[Diagnosis]:
    """A grasp loss seen in one piece's sample rows, or None.

    The friction demand beyond the scene's ``mu`` (the first such sample,
    :func:`~soft_gripper.core.validity.friction_diagnosis`) and, with
    ``on_grasp_loss: release``, a tension beyond a ``stop`` tension policy (the
    sample where it outlasted ``min_duration_s``; with ``on_grasp_loss: stop``
    that stays the tension policy's own stop at the end of the run).

    Parameters
    ----------
    S_piece : ndarray (n, len(columns))
        This piece's samples.
    S_before : list of ndarray (m_i, len(columns))
        The blocks of samples before it (a tension may have started there).
    """
    from .validity import friction_diagnosis, tension_diagnosis, tension_event

    if not len(S_piece):
        return None
    col = {n: i for i, n in enumerate(columns)}
    H, N = [col["lam1H"], col["lam2H"]], [col["lam1N"], col["lam2N"]]
    found = []
    pol = scene.grasp_loss
    if pol.mu is not None:
        found.append(friction_diagnosis(S_piece[:, 0], S_piece[:, H], S_piece[:, N], pol.mu))
    if pol.on_grasp_loss == "release" and scene.tension.policy == "stop":
        S = np.vstack([*S_before, S_piece])
        ev = tension_event(S[:, 0], S[:, H], scene.tension, dt_sample)
        if ev is not None and ev.t_report_s >= S_piece[0, 0] - 1e-12:
            found.append(tension_diagnosis(ev, scene.tension))
    found = [d for d in found if d is not None]
    return min(found, key=lambda d: d.time_s) if found else None
