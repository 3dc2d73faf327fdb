"""Weighted least squares over the experiments: estimate, intervals, correlations, diagnoses.

:func:`fit` minimises the sum of squared residuals of every experiment
(each already divided by its channel's noise) over the requested
:class:`~.parameters.Fittable` parameters with :func:`scipy.optimize.least_squares`
(trust-region reflective, the validation bounds, the optimiser's variables
scaled by the start values so each is O(1); finite-difference Jacobian).

At the optimum the covariance is ``s² (JᵀJ)⁻¹`` with J the residual Jacobian
and ``s² = 2·cost / (m − n)`` the residual variance, m the effective count of
the residuals (a reweighted channel's n samples count n / τ,
:meth:`~.replay.ReplayExperiment.effective_residuals`); the 95 % interval is
±t₀.₉₇₅(m − n) standard errors (Student's t: s² is estimated from the same
residuals; 1.96 for many).  A parameter is *not identifiable from this data*
when its interval is wider than ±50 % of its value (an absolute width for
an encoder offset, :attr:`Fittable.ident_abs`) or when it correlates with
another by |ρ| > 0.98; the diagnosis names the experiment to record.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np

from .parameters import Fittable

__all__ = ['FitResult', 'fit', 'apply', 'CORR_LIMIT', 'REL_LIMIT', 'Z95']

CORR_LIMIT = 0.98
REL_LIMIT = 0.5
Z95 = 1.959963984540054
#: least_squares' stopping rules.  The variables are scaled to O(1) and the cost is about
#: m/2 at the optimum: a relative cost decrease of FTOL is a move of ~sqrt(2 m FTOL / m)
#: ~ 1e-4 standard errors, a relative step of XTOL below 1e-2 of the smallest relative
#: standard error met (E from the static windows, ~1e-4): both stop the iteration once it
#: only moves the estimate by a small fraction of its interval; tighter rules spent their
#: evaluations chasing the forward runs' integration noise (docs/identification.md, Speed)
XTOL, FTOL, GTOL = 1e-6, 1e-8, 1e-8
#: a failed model evaluation (no equilibrium, a run leaving validity) costs this per residual
FAILED_RESIDUAL = 1e4

#: per channel: (SI -> shown, shown unit) for the residual RMS
CHANNEL_UNITS = {
    'x': (1e3, 'mm'),
    'y': (1e3, 'mm'),
    'theta': (180 / math.pi, 'deg'),
    'theta1': (180 / math.pi, 'deg'),
    'theta2': (180 / math.pi, 'deg'),
    'theta1d': (1.0, 'rad/s'),
    'theta2d': (1.0, 'rad/s'),
    'effort': (1.0, 'N*m'),
    'u1': (1.0, 'N*m'),
    'u2': (1.0, 'N*m'),
    'force': (1.0, 'N'),
    'k_effort': (1.0, 'N*m'),
}


def apply(scene, params: Sequence[Fittable], values: Sequence[float]):
    """(scene with the scene parameters set, encoder offsets (2,) rad)."""
    gripper = {}
    offsets = np.zeros(2)
    for p, v in zip(params, values):
        if p.scene_key is not None:
            section, key = p.scene_key.split('.')
            assert section == 'gripper', p.scene_key
            gripper[key] = float(v)
        elif p.name.startswith('joint_offset.'):
            offsets[1 if p.name == 'joint_offset.left' else 0] = float(v)
    if gripper:
        scene = dataclasses.replace(scene, gripper=dataclasses.replace(scene.gripper, **gripper))
    return scene, offsets


def measurement(params: Sequence[Fittable], values: Sequence[float]) -> Dict[str, float]:
    """The measurement-model parameters other than the offsets (name -> value), e.g. the
    actuators' torque constants; an experiment that reads them has ``takes_measurement``."""
    return {
        p.name: float(v)
        for p, v in zip(params, values)
        if p.scene_key is None and not p.name.startswith('joint_offset.')
    }


def _call(e, method: str, sc, off, meas):
    f = getattr(e, method)
    return f(sc, off, meas) if getattr(e, 'takes_measurement', False) else f(sc, off)


@dataclass
class FitResult:
    """What a fit found (see :meth:`to_json` for the documented keys)."""

    params: tuple
    value: np.ndarray
    stderr: np.ndarray
    covariance: np.ndarray
    correlation: np.ndarray
    residual_rms: Dict[str, float]
    residual_units: Dict[str, str]
    evaluations: int
    wall_s: float
    converged: bool
    message: str
    cost: float
    dof: int
    s2: float
    diagnoses: List[str] = field(default_factory=list)
    identifiable: np.ndarray = None
    start: np.ndarray = None
    failed_evaluations: int = 0
    starts: int = 1
    #: the 95 % quantile of Student's t with ``dof`` degrees of freedom (the residual
    #: variance is estimated from the same residuals; 1.96 for many)
    z95: float = Z95

    @property
    def ci95(self) -> np.ndarray:
        """(n, 2) lower and upper 95 % bounds."""
        return np.column_stack(
            [self.value - self.z95 * self.stderr, self.value + self.z95 * self.stderr]
        )

    def to_json(self) -> dict:
        names = [p.name for p in self.params]
        ci = self.ci95
        return {
            'parameters': [
                {
                    'name': p.name,
                    'value': float(v),
                    'stderr': float(s),
                    'ci95': [float(a), float(b)],
                    'unit': p.unit,
                    'identifiable': bool(i),
                    'start': float(s0),
                    'scene_key': p.scene_key,
                }
                for p, v, s, (a, b), i, s0 in zip(
                    self.params, self.value, self.stderr, ci, self.identifiable, self.start
                )
            ],
            'covariance': {'names': names, 'matrix': _nan_list(self.covariance)},
            'correlation': {'names': names, 'matrix': _nan_list(self.correlation)},
            'residual_rms': dict(self.residual_rms),
            'residual_units': dict(self.residual_units),
            'evaluations': int(self.evaluations),
            'wall_s': float(self.wall_s),
            'converged': bool(self.converged),
            'message': self.message,
            'cost': float(self.cost),
            'dof': int(self.dof),
            'residual_variance': float(self.s2),
            'failed_evaluations': int(self.failed_evaluations),
            'starts': int(self.starts),
            'diagnoses': list(self.diagnoses),
        }


def _nan_list(a):
    return [[None if not math.isfinite(v) else float(v) for v in row] for row in np.asarray(a)]


def _objective(scene, experiments, params, scale, counter):
    def fun(x):
        counter['n'] += 1
        values = x * scale
        try:
            sc, off = apply(scene, params, values)
            meas = measurement(params, values)
            return np.concatenate([_call(e, 'residuals', sc, off, meas) for e in experiments])
        except (ValueError, ArithmeticError, np.linalg.LinAlgError, RuntimeError):
            # no equilibrium, a run that left validity, a refused parameter: a wall
            counter['failed'] += 1
            m = counter.get('m')
            if m is None:
                raise
            return np.full(m, FAILED_RESIDUAL)

    return fun


def _solve_one(scene, experiments, params, start, scale, lo, hi, diff_step, max_nfev):
    from scipy.optimize import least_squares

    counter = {'n': 0, 'failed': 0}
    fun = _objective(scene, experiments, params, scale, counter)
    x0 = np.clip(np.asarray(start, float) / scale, lo, hi)
    # a start on a finite lower bound (a joint friction at its default 0) is moved one
    # scale unit inside: least_squares' relative finite-difference step would be a
    # fraction of its strictly-feasible nudge (~1e-12), far below the forward run's jitter
    x0 = np.where(np.isfinite(lo) & (x0 <= lo), lo + 1.0, x0)
    r0 = fun(x0)
    counter['m'] = len(r0)
    res = least_squares(
        fun,
        x0,
        bounds=(lo, hi),
        x_scale=1.0,
        method='trf',
        diff_step=diff_step,
        max_nfev=max_nfev,
        xtol=XTOL,
        ftol=FTOL,
        gtol=GTOL,
    )
    return res, counter


def _start_worker(job):
    scene, experiments, params, start, scale, lo, hi, diff_step, max_nfev = job
    res, counter = _solve_one(scene, experiments, params, start, scale, lo, hi, diff_step, max_nfev)
    return res.x, float(res.cost), counter['n'], counter['failed']


def fit(
    scene,
    experiments: Sequence,
    params: Sequence[Fittable],
    *,
    start: Optional[Sequence[float]] = None,
    starts: int = 1,
    seed: int = 0,
    diff_step: float = 1e-6,
    max_nfev: int = 200,
    progress: Optional[Callable[[str], None]] = None,
) -> FitResult:
    """Fit ``params`` of ``scene`` to ``experiments``.

    Parameters
    ----------
    scene : Scene
        The base scene (its values are the start unless ``start`` is given).
    experiments : sequence
        Objects with ``residuals(scene, offsets)`` (weighted, (m_i,)),
        ``raw_residuals(scene, offsets)`` (SI) and ``channels`` ((m_i,) names).
    params : sequence of Fittable
    start : sequence of float, optional
        Start values in parameter units.
    starts : int
        Multi-start: this many starts (the first the given one, the others
        drawn log-uniformly in [0.5, 2]× of it, offsets ±0.5°), run in
        parallel over local processes; the lowest cost wins.
    diff_step : float
        Relative finite-difference step of the scaled variables (a forward
        run with an adaptive integrator needs ~1e-4 against its tolerance).
    progress : callable, optional
        Called with a one-line status (each start's end).

    Returns
    -------
    FitResult
    """
    t_wall = time.perf_counter()
    params = tuple(params)
    if start is None:
        start = [_current(scene, p) for p in params]
    start = np.asarray(start, float)
    scale = np.array([p.scale(v) for p, v in zip(params, start)])
    bnds = np.array([p.bounds(v) for p, v in zip(params, start)])
    lo, hi = bnds[:, 0] / scale, bnds[:, 1] / scale
    rng = np.random.default_rng(seed)
    starts_list = [start]
    for _ in range(max(0, int(starts) - 1)):
        s = start * np.exp(rng.uniform(math.log(0.5), math.log(2.0), len(start)))
        s = np.where(start == 0, rng.uniform(-1, 1, len(start)) * math.radians(0.5), s)
        starts_list.append(s)
    evaluations = failed = 0
    if len(starts_list) > 1:
        import concurrent.futures as cf
        import os

        jobs = [
            (scene, list(experiments), params, s, scale, lo, hi, diff_step, max_nfev)
            for s in starts_list
        ]
        with cf.ProcessPoolExecutor(max_workers=min(len(jobs), os.cpu_count() or 1)) as ex:
            outs = list(ex.map(_start_worker, jobs))
        for i, (_, cost, n, f) in enumerate(outs):
            evaluations += n
            failed += f
            if progress:
                progress(f'start {i + 1}/{len(outs)}: cost {cost:.6g} after {n} evaluations')
        best = min(range(len(outs)), key=lambda i: outs[i][1])
        best_start = outs[best][0] * scale
    else:
        best_start = start
    res, counter = _solve_one(
        scene, experiments, params, best_start, scale, lo, hi, diff_step, max_nfev
    )
    evaluations += counter['n']
    failed += counter['failed']
    weighted = [e for e in experiments if hasattr(e, 'reweight')]
    if weighted:
        # correlated residuals (an encoder's quantisation over a hold) count once per
        # correlation length: reweight at the optimum, then refine from there
        sc, off = apply(scene, params, res.x * scale)
        for e in weighted:
            e.reweight(sc, off)
        res, counter = _solve_one(
            scene, experiments, params, res.x * scale, scale, lo, hi, diff_step, max_nfev
        )
        evaluations += counter['n'] + len(weighted)
        failed += counter['failed']
    if progress:
        progress(
            f'fit: cost {res.cost:.6g} after {counter["n"]} evaluations '
            f'({time.perf_counter() - t_wall:.2f} s)'
        )
    value = res.x * scale
    n = len(params)
    # a reweighted channel's n samples stand for n / τ independent ones, and its weighted
    # residuals' mean square is ~1 / τ: dividing their sum by the raw count m would give
    # back the factor τ the weights took out of (JᵀJ)⁻¹ (s² ≈ 0.75 on a 2 s replay, the
    # intervals ~1.15x too narrow); the degrees of freedom are the effective count
    m = len(res.fun) - sum(e.measured.size - e.effective_residuals() for e in weighted)
    dof = max(int(round(m)) - n, 1)
    s2 = 2.0 * float(res.cost) / dof
    cov = _covariance(np.asarray(res.jac, float), s2) * np.outer(scale, scale)
    with np.errstate(invalid='ignore', divide='ignore'):
        se = np.sqrt(np.clip(np.diag(cov), 0, None))
        corr = cov / np.outer(se, se)
    se = np.where(np.isfinite(se), se, np.inf)
    # residual RMS per channel, in shown units, at the optimum
    sc, off = apply(scene, params, value)
    meas = measurement(params, value)
    sq: Dict[str, list] = {}
    for e in experiments:
        raw = _call(e, 'raw_residuals', sc, off, meas)
        for ch in np.unique(e.channels):
            sq.setdefault(str(ch), []).append(raw[e.channels == ch])
    rms, units = {}, {}
    for ch, parts in sq.items():
        k, u = CHANNEL_UNITS.get(ch, (1.0, 'SI'))
        rms[ch] = float(np.sqrt(np.mean(np.concatenate(parts) ** 2)) * k)
        units[ch] = u
    from scipy.stats import t as student_t

    z95 = float(student_t.ppf(0.975, dof))
    ident, diags = _identifiability(params, value, se, corr, experiments, z95)
    converged = bool(res.status > 0) and failed < evaluations
    if not res.status > 0:
        diags.append(
            f'not converged: {res.message} after {counter["n"]} evaluations; '
            f'try --starts 4 or a start closer to the data'
        )
    if failed:
        diags.append(
            f'{failed} of {evaluations} model evaluations failed (no equilibrium or '
            f'the run left the model\'s validity); the optimiser stepped around them'
        )
    return FitResult(
        params,
        value,
        se,
        cov,
        corr,
        rms,
        units,
        evaluations,
        time.perf_counter() - t_wall,
        converged,
        str(res.message),
        float(res.cost),
        dof,
        s2,
        diags,
        ident,
        start,
        failed,
        len(starts_list),
        z95,
    )


def _covariance(J: np.ndarray, s2: float) -> np.ndarray:
    """s² (JᵀJ)⁻¹ of the scaled variables, (n, n), from the SVD of J (m, n).

    A direction whose singular value is below sqrt(eps) of the largest is not resolved
    by a finite-difference Jacobian (nor by the data): every parameter in it gets an
    infinite variance.  ``inv(JᵀJ)`` of such a J returned round-off instead, once even
    zero variances, so that two inseparable parameters passed as identifiable.
    """
    n = J.shape[1]
    if not np.all(np.isfinite(J)):
        return np.full((n, n), np.inf)
    _, sv, Vt = np.linalg.svd(J, full_matrices=False)
    keep = sv > math.sqrt(np.finfo(float).eps) * max(sv[0], 1e-300)
    V = Vt[keep].T
    cov = (V / sv[keep] ** 2) @ V.T * s2
    if not keep.all():
        lost = np.any(np.abs(Vt[~keep]) > 1e-8, axis=0)
        cov[lost, :] = np.inf
        cov[:, lost] = np.inf
    return cov


def _current(scene, p: Fittable) -> float:
    if p.scene_key is None:
        return p.default
    section, key = p.scene_key.split('.')
    return float(getattr(getattr(scene, section), key))


def _identifiability(params, value, se, corr, experiments, z95=Z95):
    used = {e.name for e in experiments}
    ident = np.ones(len(params), bool)
    diags = []
    for i, p in enumerate(params):
        half = z95 * se[i]
        lim = p.ident_abs if p.ident_abs is not None else REL_LIMIT * abs(value[i])
        if not half <= lim:
            ident[i] = False
            have = ', '.join(sorted(used))
            diags.append(
                f'{p.name} is not identifiable from this data (95 % interval '
                f'±{half * p.display_scale:.3g} {p.display_unit} around '
                f'{value[i] * p.display_scale:.4g} {p.display_unit}, experiments: '
                f'{have}); record {p.excite}'
            )
    for i in range(len(params)):
        for j in range(i + 1, len(params)):
            if math.isfinite(corr[i, j]) and abs(corr[i, j]) > CORR_LIMIT:
                ident[i] = ident[j] = False
                diags.append(
                    f'{params[i].name} and {params[j].name} are not separable from '
                    f'this data (correlation {corr[i, j]:+.4f}); record '
                    f'{params[j].excite}'
                )
    return ident, diags
