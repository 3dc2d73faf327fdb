"""The paper's figures as PNG files (matplotlib, headless Agg backend).

From a bag (:func:`plot_bag`), through :func:`soft_gripper.io.bags.extract`:

* ``fig14ab_joint_angles.png`` — joint angles θ1, θ2 against the desired
  angles (Fig. 14 a, b);
* ``fig14cde_object_pose.png`` — object x, y and θ_obj against time, with
  the predicted (static-equilibrium) pose overlaid when the bag has it
  (Fig. 14 c–e);
* ``fig10_theta_vs_x.png`` — θ_obj against x_obj (Fig. 10/11).

From the model (:func:`plot_fingertip_model`):

* ``fig7_fingertip_force.png`` — force against relative angle at
  d = 2, 4, 6, 7.5 mm for the parallel distributed and the radial model
  (Fig. 7), each curve drawn where the closed form is valid (flattened cap
  edge below 90°, docs/model.md §9).

Every plotting function returns the series it drew, ``{label: (x, y)}`` in
the units of the axes, so tests check the plotted data against the bag's
without looking at pixels.

Time axis: the message stamps, in seconds; a bag stamped in wall-clock time
(stamps after 1e6 s, i.e. not simulated time) is shifted to start at 0.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Dict, Optional, Tuple, Union

import numpy as np

__all__ = [
    'BAG_FIGURES',
    'MODEL_FIGURES',
    'FINGERTIP_D_MM',
    'plot_bag',
    'plot_joint_angles',
    'plot_object_pose',
    'plot_theta_vs_x',
    'plot_fingertip_model',
    'time_origin',
]

BAG_FIGURES = ('fig14ab_joint_angles.png', 'fig14cde_object_pose.png', 'fig10_theta_vs_x.png')
MODEL_FIGURES = ('fig7_fingertip_force.png',)
FINGERTIP_D_MM = (2.0, 4.0, 6.0, 7.5)

Series = Dict[str, Tuple[np.ndarray, np.ndarray]]

_WALL_CLOCK_S = 1e6


def _plt():
    import matplotlib

    matplotlib.use('Agg', force=True)
    import matplotlib.pyplot as plt

    return plt


def time_origin(data) -> float:
    """0 for simulated-time bags; else the earliest stamp of the bag."""
    starts = [float(s.t[0]) for s in data.topics.values() if len(s)]
    if not starts:
        return 0.0
    t0 = min(starts)
    return t0 if t0 > _WALL_CLOCK_S else 0.0


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    _plt().close(fig)
    return path


def _time_panels(fig, axes, title: str, path) -> None:
    """Grid and legend on each time-series panel, shared time axis label, title, save."""
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc='best', fontsize='small')
    axes[-1].set_xlabel('time [s]')
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, Path(path))


def _gaps(t: np.ndarray, y: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """For drawing only: NaN between samples further apart than 3x the median spacing.

    The predictor publishes nothing where no equilibrium exists; a line must
    not bridge those gaps. The returned series of the plot functions are
    the bag's data, without these NaNs.
    """
    if len(t) < 3:
        return t, y
    dt = np.diff(t)
    cut = np.flatnonzero(dt > 3.0 * np.median(dt)) + 1
    return np.insert(t.astype(float), cut, np.nan), np.insert(y.astype(float), cut, np.nan)


def _reference_steps(data, t0: float, t_end: float) -> Optional[Tuple[np.ndarray, np.ndarray]]:
    """Desired angles as a step function held to ``t_end``: (t, values (n, 2) rad)."""
    ref = data.get('/pid_controller/reference')
    if ref is None or ref.values.shape[1] < 2:
        return None
    t = np.append(ref.t - t0, max(t_end, float(ref.t[-1] - t0)))
    v = np.vstack([ref.values[:, :2], ref.values[-1:, :2]])
    return t, v


def plot_joint_angles(data, path: Union[str, os.PathLike]) -> Series:
    """Fig. 14 (a, b): θ1 and θ2 with their desired angles against time."""
    plt = _plt()
    js = data.get('/joint_states')
    if js is None:
        raise ValueError(f'{data.path}: no /joint_states messages, cannot plot joint angles')
    t0 = time_origin(data)
    t = js.t - t0
    series: Series = {}
    ref = _reference_steps(data, t0, float(t[-1]))
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 5.5))
    for k, (ax, name, col) in enumerate(
        zip(axes, ('θ1 (right finger)', 'θ2 (left finger)'), ('position_right', 'position_left'))
    ):
        y = np.degrees(js.col(col))
        ax.plot(t, y, label='measured')
        series[f'theta{k + 1}'] = (t, y)
        if ref is not None:
            yr = np.degrees(ref[1][:, k])
            ax.step(ref[0], yr, where='post', linestyle='--', label='desired')
            series[f'theta{k + 1}_desired'] = (ref[0], yr)
        ax.set_ylabel(f'{name} [deg]')
    _time_panels(fig, axes, 'Joint angles against desired (Fig. 14 a, b)', path)
    return series


def _object_poses(data, what: str):
    """The simulated and the predicted pose series of ``data`` (either may be None, not both)."""
    sim = data.get('/object_pose/simulated')
    pred = data.get('/object_pose/predicted')
    if sim is None and pred is None:
        raise ValueError(
            f'{data.path}: no /object_pose/simulated or /object_pose/predicted '
            f'messages, cannot plot {what}'
        )
    return sim, pred


def plot_object_pose(data, path: Union[str, os.PathLike]) -> Series:
    """Fig. 14 (c–e): object x, y, θ_obj against time; predicted pose overlaid."""
    plt = _plt()
    sim, pred = _object_poses(data, 'the object pose')
    t0 = time_origin(data)
    series: Series = {}
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7, 7.5))
    spec = (('x', 'x_obj [mm]', 1e3), ('y', 'y_obj [mm]', 1e3), ('theta', 'θ_obj [deg]', None))
    for ax, (col, label, scale) in zip(axes, spec):
        for s, name, kw in ((sim, 'simulated', dict()), (pred, 'predicted', dict(linestyle='--'))):
            if s is None:
                continue
            y = s.col(col) * scale if scale else np.degrees(s.col(col))
            t = s.t - t0
            ax.plot(*_gaps(t, y), label=name, **kw)
            series[f'{col}_{name}'] = (t, y)
        ax.set_ylabel(label)
    _time_panels(fig, axes, 'Object pose against time (Fig. 14 c–e)', path)
    return series


def plot_theta_vs_x(data, path: Union[str, os.PathLike]) -> Series:
    """Fig. 10/11: object orientation θ_obj against position x_obj."""
    plt = _plt()
    sim, pred = _object_poses(data, 'θ_obj against x')
    series: Series = {}
    fig, ax = plt.subplots(figsize=(6, 5))
    if sim is not None:
        x, y = sim.col('x') * 1e3, np.degrees(sim.col('theta'))
        ax.plot(x, y, label='simulated')
        series['simulated'] = (x, y)
    if pred is not None:
        x, y = pred.col('x') * 1e3, np.degrees(pred.col('theta'))
        ax.plot(x, y, linestyle='none', marker='.', markersize=3, label='predicted')
        series['predicted'] = (x, y)
    ax.set_xlabel('x_obj [mm]')
    ax.set_ylabel('θ_obj [deg]')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize='small')
    ax.set_title('Object orientation against position (Fig. 10/11)')
    fig.tight_layout()
    _save(fig, Path(path))
    return series


def plot_bag(bag: Union[str, os.PathLike], out_dir: Union[str, os.PathLike]) -> Dict[str, Series]:
    """Write the three bag figures of a bag into ``out_dir``.

    A figure whose topics are absent from the bag is skipped.

    Returns
    -------
    dict
        ``{file name: series drawn}`` of the figures written.

    Raises
    ------
    ValueError
        The bag holds none of the topics of any figure.
    """
    from .bags import extract

    data = extract(bag)
    out = Path(out_dir)
    written: Dict[str, Series] = {}
    reasons = []
    for name, fn in zip(BAG_FIGURES, (plot_joint_angles, plot_object_pose, plot_theta_vs_x)):
        try:
            written[name] = fn(data, out / name)
        except ValueError as e:
            reasons.append(str(e))
    if not written:
        raise ValueError('; '.join(reasons))
    return written


def fingertip_curves(params=None, d_mm=FINGERTIP_D_MM, n: int = 181):
    """Fig. 7 data: ``{(model, d_mm): (theta_p_deg, force_N)}`` where the law is valid.

    ``model`` is ``'parallel'`` (F = πEd²/cos θp, perpendicular to the back
    plate) or ``'radial'`` (F = πEd², through the centre); θp spans the
    angles where the flattened cap's edge stays below 90°.
    """
    from ..core import fingertip as ft
    from ..core.params import GripperParams

    p = params if params is not None else GripperParams()
    out = {}
    for d in d_mm:
        dm = d * 1e-3
        limit = math.pi / 2 - math.acos(max(-1.0, min(1.0, 1.0 - dm / p.a)))
        th = np.linspace(-limit, limit, n)[1:-1]
        out[('parallel', d)] = (np.degrees(th), np.asarray(ft.parallel_normal_force(dm, th, p.E)))
        out[('radial', d)] = (np.degrees(th), np.asarray(ft.radial_force(dm, th, p.E)))
    return out


def plot_fingertip_model(out_dir: Union[str, os.PathLike], params=None) -> Dict[str, Series]:
    """Fig. 7: fingertip force against relative angle, both models, d = 2…7.5 mm.

    Returns
    -------
    dict
        ``{'fig7_fingertip_force.png': {"parallel d=2 mm": (deg, N), ...}}``.
    """
    plt = _plt()
    curves = fingertip_curves(params)
    fig, ax = plt.subplots(figsize=(8.5, 5))
    series: Series = {}
    colors = plt.rcParams['axes.prop_cycle'].by_key()['color']
    for i, d in enumerate(FINGERTIP_D_MM):
        c = colors[i % len(colors)]
        for model, ls in (('parallel', '-'), ('radial', '--')):
            x, y = curves[(model, d)]
            label = f'{model} d={d:g} mm'
            ax.plot(x, y, linestyle=ls, color=c, label=label)
            series[label] = (x, y)
    ax.set_xlabel('relative angle θp [deg]')
    ax.set_ylabel('force [N]')
    ax.set_title(
        'Fingertip force against relative angle (Fig. 7)\n'
        'solid: parallel distributed model, dashed: radial model'
    )
    ax.grid(True, alpha=0.3)
    ax.legend(loc='upper left', bbox_to_anchor=(1.02, 1.0), fontsize='small')
    fig.tight_layout()
    _save(fig, Path(out_dir) / MODEL_FIGURES[0])
    return {MODEL_FIGURES[0]: series}
