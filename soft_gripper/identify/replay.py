"""The replay experiment: the recorded run replayed through the scene, closed loop.

The scene's schedule under its PID (``finger_dynamics: true``, ``controller:
pid``) is simulated with the candidate parameters and compared, at the
recorded stamps, with the recorded joint angles (the encoders add the
offsets), joint rates, efforts and the measured pose.  The transients carry
the damping (c_n, c_t) and the fingers' inertia (I_f, into which
``gripper_sim``'s ``actuator_inertia`` adds); the holds carry E.

This needs a bag recorded from the scene's own schedule (``soft-gripper
record``, or ``bag_recorder`` during a ``grasp_sequencer`` run of the scene);
:class:`ReplayExperiment` refuses a bag whose duration does not fit it.
Replaying the recorded joint angles as a prescribed motion (fingers off,
the object's motion alone) is :class:`PrescribedReplay`: any recording of
the scene's length, on Python BDF (the compiled kernels take a schedule's
ramps only).

Noise per channel is estimated from the data: the scatter of each channel
within the settled windows (:func:`~.static.settled_windows`), floored by
one encoder count for the angles, the efforts' relative to the torque
(:func:`~.static.relative_effort_noise`), and each channel's samples are
counted by their correlation (:meth:`ReplayExperiment.reweight`).  Samples
inside the static experiment's windows of the same recording are left out
(``exclude``): the window means are made of them.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .static import ENCODER_COUNTS, FLOOR, relative_effort_noise

__all__ = [
    'ReplayExperiment',
    'PrescribedReplay',
    'SampledJointMotion',
    'ReplayRefused',
    'REPLAY_RTOL',
    'REPLAY_DIFF_STEP',
    'CHANNELS',
]

#: the forward run's tolerance (the compiled Rodas4's rtol; atol 1e-3 of it).  Measured on
#: one 8 s Table II bag (bench/identification.py, docs/identification.md "Speed"): E, c_n, c_t
#: fitted at rtol 1e-4 agree with the fit at 1e-6 to < 0.01 of their standard errors, at a
#: ninth of the cost per forward run; the integration error there (~1e-7 m) is a thousandth
#: of the pose noise.  The finite-difference step must stay well above the run's error:
#: :data:`REPLAY_DIFF_STEP`.
REPLAY_RTOL = 1e-4
#: relative finite-difference step of the parameters in a replay fit: the error of an
#: adaptive run at :data:`REPLAY_RTOL` jumps as its step sequence changes, so a step of 1e-2
#: (the derivative's truncation error ~1 %, which moves the Gauss-Newton iterate and the
#: interval by less than that) keeps that jitter out of the Jacobian
REPLAY_DIFF_STEP = 1e-2
#: the forward runs' integrator: the compiled one (one kernel call per segment)
REPLAY_INTEGRATOR = 'rodas4'
CHANNELS = ('theta1', 'theta2', 'theta1d', 'theta2d', 'u1', 'u2', 'x', 'y', 'theta')


class ReplayRefused(ValueError):
    """The bag cannot be replayed through this scene (which and why)."""


def channel_noise(series, windows, encoder_counts: int = ENCODER_COUNTS) -> np.ndarray:
    """One-sample noise (9,) of :data:`CHANNELS` from the settled windows' scatter."""
    q = 2.0 * math.pi / encoder_counts
    # a quantised angle's error is up to half a count and constant over a hold: the white
    # noise of a uniform error (q/sqrt(12)) would let a thousand samples of one hold
    # claim a precision they do not have; one count is the angle's noise here
    floor = np.array(
        [q] * 2 + [1e-4] * 2 + [FLOOR['effort']] * 2 + [FLOOR['x'], FLOOR['y'], FLOOR['theta']]
    )
    stds = []
    for w in windows:
        m = (series.t >= w.t0) & (series.t <= w.t1)
        pm = (series.t_pose >= w.t0) & (series.t_pose <= w.t1)
        if m.sum() < 3 or pm.sum() < 3:
            continue
        stds.append(
            np.concatenate(
                [
                    series.position[m].std(0),
                    series.velocity[m].std(0),
                    series.effort[m].std(0),
                    series.pose[pm].std(0),
                ]
            )
        )
    if not stds:
        raise ReplayRefused(
            f'{series.path}: no settled window with a pose to estimate the '
            f'noise from; record >= 0.3 s at rest after a motion'
        )
    return np.maximum(np.median(np.array(stds), 0), floor)


def autocorrelation_time(r: np.ndarray, cutoff: float = 0.05) -> float:
    """Integrated autocorrelation time 1 + 2 Σ ρ_k of a sequence (in samples, >= 1),
    summed over the lags while ρ_k stays above ``cutoff``."""
    r = np.asarray(r, float) - np.mean(r)
    n = len(r)
    if n < 3 or not np.any(r):
        return 1.0
    f = np.fft.rfft(r, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[:n]
    acf = acf / acf[0]
    below = np.flatnonzero(acf[1:] <= cutoff)
    k = below[0] if len(below) else n - 1
    return float(min(max(1.0 + 2.0 * np.sum(acf[1 : k + 1]), 1.0), n))


class ReplayExperiment:
    """Residuals of a recorded run against the scene's closed-loop replay.

    Parameters
    ----------
    scene : Scene
        The base scene (its schedule is what was recorded).
    series : RecordedSeries
    windows : list of Window
        The series' settled windows (for the noise estimate).
    every : int
        Compare every ``every``-th recorded sample (1 kHz → 100 Hz with 10).
    exclude : sequence of Window, optional
        Spans whose samples another experiment already compares (the static
        experiment's averaged windows of this series): left out here, so that no
        measurement is counted twice.
    """

    name = 'replay'

    #: the compared channels, indices into :data:`CHANNELS`
    keep = tuple(range(len(CHANNELS)))
    integrator = REPLAY_INTEGRATOR

    def _check(self, scene) -> None:
        eff = scene.effects
        if not (eff.finger_dynamics and eff.controller == 'pid'):
            raise ReplayRefused(
                f'{scene.source}: the replay needs the fingers under the '
                f'scene\'s PID (effects.finger_dynamics: true, controller: '
                f'pid); this scene has finger_dynamics: '
                f'{eff.finger_dynamics}, controller: {eff.controller}'
            )

    def __init__(
        self,
        scene,
        series,
        windows,
        *,
        every: int = 10,
        rtol: float = REPLAY_RTOL,
        exclude: Sequence = (),
    ):
        self._check(scene)
        t = series.t - series.t[0]
        if t[-1] > scene.duration_s + 0.05 or t[-1] < 0.5 * scene.duration_s:
            raise ReplayRefused(
                f'{series.path}: the recording lasts {t[-1]:.3f} s; the scene '
                f'{scene.name!r} ({scene.source}) lasts {scene.duration_s:.3f} s '
                f'-- replay a bag of that scene\'s schedule'
            )
        if not len(series.t_pose):
            raise ReplayRefused(
                f'{series.path}: the replay needs the measured pose ({series.pose_topic})'
            )
        from ..core.integrators import resolve_settings

        self.rtol = rtol
        #: resolved once: every forward run takes the same settings (no re-validation)
        self.settings = resolve_settings(self.integrator, rtol, scene=scene.integrator)
        idx = np.arange(0, len(t), max(1, int(every)))
        self.t = t[idx]
        # the model is sampled at the compared rate only (the samples' derived columns cost
        # as much as the integration at this tolerance); on a regular recording the compared
        # stamps fall on that grid and the interpolation below moves them by the jitter only
        dt_cmp = float(np.median(np.diff(self.t))) if len(self.t) > 1 else 1e-3
        self.sample_rate_hz = max(round(scene.duration_s / dt_cmp), 1) / scene.duration_s
        # the static experiment's window means are made of these very samples (efforts and
        # pose): compared here as well, they would count as a second, independent
        # measurement of E (measured: static and replay estimates of E correlated +0.44
        # over 20 draws, the joint interval ~1.6x too narrow; docs/identification.md)
        counted = np.zeros(len(idx), bool)
        for w in exclude:
            counted |= (series.t[idx] >= w.t0) & (series.t[idx] <= w.t1)
        idx, self.t = idx[~counted], self.t[~counted]
        tp = series.t_pose - series.t[0]
        meas = np.column_stack(
            [
                series.position[idx],
                series.velocity[idx],
                series.effort[idx],
                np.column_stack([np.interp(self.t, tp, series.pose[:, k]) for k in range(3)]),
            ]
        )
        k = list(self.keep)
        self.names = [CHANNELS[i] for i in k]
        self.measured = meas[:, k]  # (n, len(keep))
        self.sigma = channel_noise(series, windows)[k]  # (len(keep),)
        #: the efforts' relative noise (2,) (:func:`~.static.relative_effort_noise`), None:
        #: one scatter per channel
        self.rel_effort = relative_effort_noise(series, windows)
        self._effort_cols = [i for i, c in enumerate(self.names) if c in ('u1', 'u2')]
        #: each sample's noise (n, len(keep)); the efforts' scaled from a reference torque,
        #: first the measured one, then the model's at the optimum (:meth:`reweight`)
        self.sample_sigma = self._sample_sigma(self.measured)
        self.channels = np.repeat(np.array(self.names)[None, :], len(self.t), 0).ravel()
        #: per channel: sqrt(n_eff / n) of its residual sequence (:meth:`reweight`)
        self.weights = np.ones(len(k))
        self.evaluations = 0
        self.wall_s = 0.0

    def reweight(self, scene, offsets) -> np.ndarray:
        """Count each channel's samples by their correlation, from the residuals here.

        Least squares takes the residuals as independent; an encoder's quantisation
        error is not (over a hold it is one constant, flipping by a count as the
        angle creeps), nor is any slow model error.  With τ the integrated
        autocorrelation time of a channel's residuals (1 + 2 Σ ρ_k, summed while
        ρ_k > 0.05), its n samples carry n_eff = n / τ independent ones; the
        channel's weight becomes sqrt(n_eff / n) = 1 / sqrt(τ), so that the
        estimate and its interval do not trust the correlated samples n times over.
        """
        model = self.model(scene, offsets)
        # the efforts' noise scaled from the model's torque, not the sample's own: a weight
        # set by the measured value down-weights the samples whose noise is positive
        self.sample_sigma = self._sample_sigma(model)
        r = (model - self.measured) / self.sample_sigma
        self.weights = np.array(
            [1.0 / math.sqrt(autocorrelation_time(r[:, k])) for k in range(r.shape[1])]
        )
        return self.weights

    def _sample_sigma(self, reference: np.ndarray) -> np.ndarray:
        """Each sample's noise, (n, len(keep)): :attr:`sigma`, the efforts' from
        ``reference`` (n, len(keep)) × their relative noise."""
        sig = np.repeat(self.sigma[None, :], len(self.t), 0)
        if self.rel_effort is not None:
            for c in self._effort_cols:
                rel = self.rel_effort[CHANNELS.index(self.names[c]) - CHANNELS.index('u1')]
                sig[:, c] = np.hypot(rel * np.abs(reference[:, c]), FLOOR['effort'])
        return sig

    def effective_residuals(self) -> float:
        """The count of independent residuals these stand for: Σ over the channels of
        n / τ (= n · weight²); the residual variance's degrees of freedom use it."""
        return float(len(self.t) * np.sum(self.weights**2))

    def model(self, scene, offsets) -> np.ndarray:
        """The replay at the compared stamps, (n, 9) like :attr:`measured`."""
        import time

        t0 = time.perf_counter()
        r = self._run(scene, offsets)
        self.evaluations += 1
        self.wall_s += time.perf_counter() - t0
        tr = r.column('t')
        cols = []
        for name in self.names:
            v = r.column(name)
            if name in ('theta1', 'theta2'):
                v = v + offsets[CHANNELS.index(name)]
            cols.append(np.interp(self.t, tr, v))
        return np.column_stack(cols)

    def _run(self, scene, offsets):
        from ..core.simulation import simulate
        from .synthetic import with_offsets

        return simulate(
            with_offsets(scene, offsets), self.settings, sample_rate_hz=self.sample_rate_hz
        )

    def raw_residuals(self, scene, offsets) -> np.ndarray:
        return (self.model(scene, offsets) - self.measured).ravel()

    def residuals(self, scene, offsets) -> np.ndarray:
        r = (self.model(scene, offsets) - self.measured) / self.sample_sigma
        return (r * self.weights).ravel()


#: the prescribed replay's integrator: the compiled Rodas4 evaluates only a schedule's
#: minimum-jerk ramps, a motion given by samples needs one that calls it (BDF: ~10x
#: faster than Radau here)
PRESCRIBED_INTEGRATOR = 'bdf'
#: knot spacing of the quintic least-squares spline through the recorded joint angles
#: (s): wide enough to average the encoder's quantisation out of the acceleration (the
#: object's load sees θ̈), narrow against a set-point ramp (Table II: 0.2 s)
KNOT_S = 0.01


class SampledJointMotion:
    """The recorded joint angles as a prescribed motion: ``t -> (θ1, θ2, θ̇1, θ̇2, θ̈1, θ̈2)``.

    A quintic least-squares B-spline with knots every ``knot_s`` through the
    measured angles (t from the recording's start), minus the encoder offsets;
    held at its end values outside the recording.
    """

    def __init__(self, t: np.ndarray, position: np.ndarray, knot_s: float = KNOT_S):
        from scipy.interpolate import make_lsq_spline

        k = 5
        n_in = max(int((t[-1] - t[0]) / knot_s), 1)
        inner = np.linspace(t[0], t[-1], n_in + 1)[1:-1]
        knots = np.concatenate([[t[0]] * (k + 1), inner, [t[-1]] * (k + 1)])
        self.spline = make_lsq_spline(t, position, knots, k=k, axis=0)
        self.d1, self.d2 = self.spline.derivative(1), self.spline.derivative(2)
        self.t0, self.t1 = float(t[0]), float(t[-1])
        self.offsets = np.zeros(2)

    def __call__(self, t):
        t = min(max(float(t), self.t0), self.t1)
        return np.concatenate([self.spline(t) - self.offsets, self.d1(t), self.d2(t)]).tolist()


class PrescribedReplay(ReplayExperiment):
    """The object's motion with the recorded joint angles prescribed: c_n, c_t (and E).

    The fingers' dynamics are off (``finger_dynamics: false``, no controller): the
    joints follow the recorded angles (minus the encoder offsets;
    :class:`SampledJointMotion`) and the model's object pose is compared with the
    measured one at the recorded stamps.  The fingers' inertia, the PID and any
    actuator effect drop out: what is left is the fingertips' law and damping, so
    c_n and c_t are not traded against an actuator error.  The recording need not
    follow the scene's schedule in its set-points (only its duration bounds the run).
    """

    name = 'prescribed'
    keep = tuple(CHANNELS.index(c) for c in ('x', 'y', 'theta'))
    integrator = PRESCRIBED_INTEGRATOR

    def _check(self, scene) -> None:
        pass  # any scene: its fingers are switched to prescribed in _run

    def __init__(self, scene, series, windows, **kwargs):
        super().__init__(scene, series, windows, **kwargs)
        self.motion = SampledJointMotion(series.t - series.t[0], series.position)

    def _run(self, scene, offsets):
        import dataclasses

        from ..core.simulation import simulate

        eff = dataclasses.replace(scene.effects, finger_dynamics=False, controller='none')
        self.motion.offsets = np.asarray(offsets, float)
        return simulate(
            dataclasses.replace(scene, effects=eff),
            self.settings,
            sample_rate_hz=self.sample_rate_hz,
            joint_motion=self.motion,
        )
