"""The static experiment: settled windows against the equilibrium and its holding torques.

In a window where the joints have been at rest for a dwell, the object is at
the static equilibrium of docs/model.md §8 for the joint angles, and each
joint motor holds the torque that balances the fingertip's forces on its
finger.  With the deformations eliminated (M3, M4′) the potential is
``V(x, y, θ; θ1, θ2)`` and, at the stationary pose, the holding torque of
joint i is the partial derivative at fixed pose (the pose derivatives vanish
there)::

    u_i = ∂V/∂θ_i = Σ_tips  ∂U/∂dn · ∂dn/∂θ_i + ∂U/∂dt · ∂dt/∂θ_i + ∂U/∂θp · ∂θp/∂θ_i

with ``∂dn/∂θ_i = −Φ[tip, θ_i]``, ``∂dt/∂θ_i = −Φ[2 + tip, θ_i]`` (the constraint
Jacobian of :func:`~soft_gripper.core.kinematics.constraints` with d = 0) and
``θp1 = θ1 − θ``, ``θp2 = θ2 + θ`` (∂θp_i/∂θ_j = δ_ij).  At rest the PID's
output is exactly this torque, so a recorded effort is a measurement of it
(``test/identify/test_static.py`` checks the law against a simulated hold to
1e-5 N·m).  E scales the forces at a given deformation: at Table II's
set-points E × 1.3 moves the pose by < 0.1 mm but the holding torque by ~25 %;
an encoder zero offset shifts the angles the model is solved at.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Sequence

import numpy as np

from ..core import fingertip as ft
from ..core.equilibrium import EquilibriumSolver, NoEquilibrium
from ..core.kinematics import TH1, constraints

__all__ = [
    'Window',
    'settled_windows',
    'holding_torques',
    'StaticExperiment',
    'ENCODER_COUNTS',
    'DWELL_S',
    'BAND_RAD',
    'relative_effort_noise',
]

#: encoder resolution assumed for the quantisation floor of the angle noise (2^16 counts/rev)
ENCODER_COUNTS = 2**16
#: joints at rest for at least this long make a settled window ...
DWELL_S = 0.3
#: ... rest: both joint angles stay within this band over the dwell
BAND_RAD = math.radians(0.02)
#: of each window, the last USE_S seconds are averaged (the earliest part is still settling)
USE_S = 0.2
#: noise floors (one sample), so a noise-free channel does not get an infinite weight
FLOOR = {'x': 1e-7, 'y': 1e-7, 'theta': 1e-6, 'effort': 1e-5}


@dataclass(frozen=True)
class Window:
    """A settled window, averaged.

    Attributes
    ----------
    t0, t1 : float
        Its span (the averaged part), s.
    theta : ndarray, shape (2,)
        Mean measured joint angles, rad.
    effort : ndarray, shape (2,)
        Mean measured joint efforts, N·m.
    pose : ndarray, shape (3,)
        Mean measured pose (x, y, θ), m and rad (nan without a pose).
    n, n_pose : int
        Joint-state and pose samples averaged.
    sigma_effort, sigma_pose : ndarray
        Standard error of the means, (2,) N·m and (3,) m, rad.
    sigma_theta : float
        Uncertainty of the mean angle (the encoder's quantisation), rad.
    """

    t0: float
    t1: float
    theta: np.ndarray
    effort: np.ndarray
    pose: np.ndarray
    n: int
    n_pose: int
    sigma_effort: np.ndarray
    sigma_pose: np.ndarray
    sigma_theta: float


def _runs(mask: np.ndarray):
    """(start, stop) index pairs of the True runs of ``mask``."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def settled_windows(
    series,
    *,
    dwell_s: float = DWELL_S,
    band_rad: float = BAND_RAD,
    use_s: float = USE_S,
    encoder_counts: int = ENCODER_COUNTS,
) -> List[Window]:
    """The settled windows of a :class:`~soft_gripper.io.series.RecordedSeries`.

    A joint-state sample is at rest when both angles stayed within ``band_rad``
    over the preceding ``dwell_s``; each run of such samples gives one window:
    its last ``use_s`` seconds averaged.  The standard errors are the samples'
    scatter over the square root of their count (floored by :data:`FLOOR`).
    """
    t, th = series.t, series.position
    if len(t) < 3:
        return []
    dt = float(np.median(np.diff(t)))
    k = max(2, int(round(dwell_s / dt)))
    if len(t) <= k:
        return []
    from numpy.lib.stride_tricks import sliding_window_view

    span = np.zeros(len(t), bool)
    w = sliding_window_view(th, k, axis=0)  # (n-k+1, 2, k)
    span[k - 1 :] = np.all(w.max(-1) - w.min(-1) <= band_rad, axis=1)
    q = 2.0 * math.pi / encoder_counts
    out = []
    for a, b in _runs(span):
        sel = slice(a, b)
        t_end = t[b - 1]
        use = (t >= max(t_end - use_s, t[a] - dwell_s)) & (t <= t_end)
        sel = np.flatnonzero(use)
        n = len(sel)
        e = series.effort[sel]
        sig_e = np.maximum(e.std(0, ddof=1) if n > 1 else 0.0, FLOOR['effort']) / math.sqrt(n)
        if len(series.t_pose):
            pm = (series.t_pose >= t[sel[0]]) & (series.t_pose <= t_end)
            P = series.pose[pm]
        else:
            P = np.zeros((0, 3))
        if len(P) > 1:
            floor = np.array([FLOOR['x'], FLOOR['y'], FLOOR['theta']])
            pose, sig_p = P.mean(0), np.maximum(P.std(0, ddof=1), floor) / math.sqrt(len(P))
        else:
            pose, sig_p = np.full(3, np.nan), np.full(3, np.inf)
        # the mean of a quantised angle keeps its quantisation error (no averaging out)
        sig_th = max(
            float(np.max(th[sel].std(0, ddof=1))) / math.sqrt(n) if n > 1 else 0.0,
            q / math.sqrt(12.0),
        )
        out.append(
            Window(
                float(t[sel[0]]),
                float(t_end),
                th[sel].mean(0),
                e.mean(0),
                pose,
                n,
                len(P),
                sig_e,
                sig_p,
                sig_th,
            )
        )
    return out


def relative_effort_noise(series, windows):
    """The efforts' relative scatter (std / |mean|, per joint, (2,)) within the settled
    windows, the median over them; None without a window under load.

    The efforts' noise is taken proportional to the torque (a current sensor's gain
    error, a motor's ripple): at the transients' torques, ~10x the holds', a sample is as
    much noisier.  One scatter per channel, from the holds, made them look ~2x more
    precise there than they were (docs/identification.md).
    """
    rel = []
    for w in windows:
        m = (series.t >= w.t0) & (series.t <= w.t1)
        e = series.effort[m]
        if len(e) > 2 and np.all(np.abs(e.mean(0)) > 10 * FLOOR['effort']):
            rel.append(e.std(0, ddof=1) / np.abs(e.mean(0)))
    return np.median(np.array(rel), axis=0) if rel else None


def holding_torques(solver: EquilibriumSolver, r) -> np.ndarray:
    """Joint torques (N·m, right, left) that hold the equilibrium ``r`` (module docstring).

    Parameters
    ----------
    solver : EquilibriumSolver
        The solver (parameters, effects, κ) that found ``r``.
    r : EquilibriumResult
    """
    p = solver.params
    q = [r.x, r.y, r.theta, r.theta1, r.theta2, 0.0, 0.0, 0.0, 0.0]
    _, Phi, _, _ = constraints(p, q, [0.0] * 9, solver.kappa)
    has_dt = solver.effects.has_dt
    u = np.zeros(2)
    for tip in range(2):
        if solver.effects.fingertip_model == 'radial':
            g_d, g_t, g_th = ft.radial_gradient_cs(r.dn[tip], p.E), 0.0, 0.0
        else:
            thp = r.theta_p[tip]
            g_d, g_t, g_th = ft.parallel_gradient_cs(
                r.dn[tip],
                r.dt[tip] if has_dt else 0.0,
                math.cos(thp),
                math.tan(thp),
                p.E,
                solver.effects.sigma if has_dt else 0.0,
            )
        for j in range(2):
            u[j] -= g_d * Phi[tip, TH1 + j]
            if has_dt:
                u[j] -= g_t * Phi[2 + tip, TH1 + j]
        u[tip] += g_th
    return u


class StaticExperiment:
    """Residuals of the settled windows for a candidate scene and encoder offsets.

    Channels: ``effort`` (N·m), ``x``, ``y`` (m), ``theta`` (rad); the residuals
    are whitened by their covariance (:meth:`covariance`: the measurement's
    standard errors and the window's angle uncertainty propagated through the
    model, computed once at the first evaluation).

    Parameters
    ----------
    windows : list of Window
    use_pose : bool
        Include the pose channels (windows without a pose have none anyway).
    """

    name = 'static'

    def __init__(
        self, windows: Sequence[Window], use_pose: bool = True, scene=None, offsets=(0.0, 0.0)
    ):
        self.windows = list(windows)
        self.use_pose = use_pose
        #: why windows were left out (:meth:`screen`)
        self.excluded: List[str] = []
        if scene is not None:
            self.screen(scene, offsets)
        self._setup()

    def screen(self, scene, offsets=(0.0, 0.0)) -> None:
        """Leave out the windows without a static grasp under ``scene`` (said in
        :attr:`excluded`): a dynamic hold beyond the fold of docs/model.md §8 has no
        equilibrium to compare with."""
        solver = EquilibriumSolver(
            scene.gripper, scene.effects, scene.kappa(), initial_pose=scene.initial_pose
        )
        keep = []
        for w in self.windows:
            th = w.theta - np.asarray(offsets, float)
            try:
                r = solver.solve(
                    float(th[0]),
                    float(th[1]),
                    guess=w.pose if np.all(np.isfinite(w.pose)) else None,
                )
                ok, why = r.is_grasp, f'a {r.stability}, not a grasp'
            except NoEquilibrium as e:
                ok, why = False, e.reason
            if ok:
                keep.append(w)
            else:
                deg = np.degrees(w.theta).round(3).tolist()
                self.excluded.append(
                    f'settled window {w.t0:.3f}-{w.t1:.3f} s at {deg} deg left '
                    f'out: no static grasp there under the start values '
                    f'({why})'
                )
        self.windows = keep

    def _setup(self) -> None:
        self._sig = None
        self.labels = []
        for i, w in enumerate(self.windows):
            self.labels += [('effort', i)] * 2
            if self.use_pose and np.all(np.isfinite(w.pose)):
                self.labels += [('x', i), ('y', i), ('theta', i)]
        self.channels = np.array([c for c, _ in self.labels])

    def _model(self, scene, offsets, eps=None):
        """Predicted (effort, pose) per window, stacked like the residual."""
        solver = EquilibriumSolver(
            scene.gripper, scene.effects, scene.kappa(), initial_pose=scene.initial_pose
        )
        out = []
        for w in self.windows:
            th = w.theta - offsets + (0.0 if eps is None else eps)
            r = solver.solve(
                float(th[0]), float(th[1]), guess=w.pose if np.all(np.isfinite(w.pose)) else None
            )
            if not r.is_grasp:
                raise NoEquilibrium(
                    th[0], th[1], 'stability', f'the equilibrium is a {r.stability}, not a grasp'
                )
            out.append(holding_torques(solver, r))
            if self.use_pose and np.all(np.isfinite(w.pose)):
                out.append(r.pose)
        return np.concatenate(out)

    def measured(self) -> np.ndarray:
        v = []
        for w in self.windows:
            v.append(w.effort)
            if self.use_pose and np.all(np.isfinite(w.pose)):
                v.append(w.pose)
        return np.concatenate(v)

    def covariance(self, scene, offsets) -> np.ndarray:
        """Covariance (m, m) of the residuals: the measurement's variances plus the angle
        uncertainty through the model, ``C = diag(σ²) + Σ_j σ_θ² g_j g_jᵀ`` per window with
        ``g_j = ∂model/∂θ_j`` (computed once, at the first evaluation).

        A window's two angle errors are each one constant (the encoder's quantisation),
        shared by all of its residuals: both efforts and the pose move together with
        them.  Taken as independent (the diagonal alone) they were counted five times
        per window, the interval of E from two windows ~1.4x too narrow
        (docs/identification.md); windows are independent (block diagonal).
        """
        if self._sig is None:
            m0 = self._model(scene, offsets)
            s = []
            for w in self.windows:
                s.append(w.sigma_effort)
                if self.use_pose and np.all(np.isfinite(w.pose)):
                    s.append(w.sigma_pose)
            C = np.diag(np.concatenate(s) ** 2)
            block = np.array([i for _, i in self.labels])
            same = block[:, None] == block[None, :]
            sig_th = np.array([self.windows[i].sigma_theta for i in block])
            h = 1e-6
            for j in range(2):
                e = np.zeros(2)
                e[j] = h
                g = (self._model(scene, offsets, e) - m0) / h * sig_th
                C = C + np.where(same, np.outer(g, g), 0.0)
            self._sig = C
            self._chol = np.linalg.cholesky(C)  # lower: C = L Lᵀ
        return self._sig

    def sigma(self, scene, offsets) -> np.ndarray:
        """Standard error of each residual, (m,): the square root of the covariance's diagonal."""
        return np.sqrt(np.diag(self.covariance(scene, offsets)))

    def residuals(self, scene, offsets) -> np.ndarray:
        """Whitened model − measured, ``L⁻¹ r`` with ``C = L Lᵀ`` (:meth:`covariance`),
        shape (len(labels),): independent, of unit variance."""
        from scipy.linalg import solve_triangular

        self.covariance(scene, offsets)
        r = self._model(scene, offsets) - self.measured()
        return solve_triangular(self._chol, r, lower=True)

    def raw_residuals(self, scene, offsets) -> np.ndarray:
        """model − measured, SI, shape (len(labels),)."""
        return self._model(scene, offsets) - self.measured()
