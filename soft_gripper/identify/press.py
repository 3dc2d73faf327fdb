"""The fingertip-press experiment (Fig. 7): a table of θ_p, d and the measured normal force.

A CSV with a header naming ``theta_p_deg`` (or ``theta_p`` in rad), ``d_m``
(or ``d``) and ``force_N`` (or ``force``); one row per press.  The model is
the scene's fingertip law pressed on a plane
(:func:`~soft_gripper.core.fingertip.parallel_normal_force`, or
``radial_force`` for ``fingertip_model: radial``), which is linear in E: the
table identifies E alone.  The residuals are weighted by one newton; the
intervals are scaled by the residual variance, so that weight does not enter
them.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from ..core import fingertip as ft

__all__ = ['PressExperiment', 'PressTableError', 'read_press_table']


class PressTableError(ValueError):
    """A press table is refused: file, row or column, and why."""


def read_press_table(path) -> np.ndarray:
    """(n, 3) rows of (θ_p rad, d m, force N) from the CSV at ``path``."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise PressTableError(f'{path}: cannot be read: {e.strerror}') from None
    rows = list(csv.DictReader(text.splitlines()))
    if not rows:
        raise PressTableError(f'{path}: no rows (expected a header theta_p_deg,d_m,force_N)')
    cols = rows[0].keys()
    pick = {}
    for want, alts in (
        ('theta', ('theta_p_deg', 'theta_p')),
        ('d', ('d_m', 'd')),
        ('force', ('force_N', 'force')),
    ):
        name = next((a for a in alts if a in cols), None)
        if name is None:
            raise PressTableError(
                f'{path}: no column {" or ".join(alts)} (columns: {", ".join(cols)})'
            )
        pick[want] = name
    out = []
    for i, r in enumerate(rows, start=2):
        try:
            vals = [float(r[pick[k]]) for k in ('theta', 'd', 'force')]
        except (TypeError, ValueError):
            raise PressTableError(
                f'{path}: line {i}: not a number in {[r.get(pick[k]) for k in pick]}'
            ) from None
        if not all(math.isfinite(v) for v in vals):
            raise PressTableError(f'{path}: line {i}: non-finite value {vals}')
        if pick['theta'] == 'theta_p_deg':
            vals[0] = math.radians(vals[0])
        out.append(vals)
    return np.array(out, float)


class PressExperiment:
    """Residuals (N) of a press table against the scene's fingertip law."""

    name = 'press'

    def __init__(self, table: np.ndarray, source: str = '<table>'):
        self.table = np.asarray(table, float)
        self.source = source
        self.channels = np.array(['force'] * len(self.table))

    def raw_residuals(self, scene, offsets) -> np.ndarray:
        th, d, f = self.table.T
        law = (
            ft.radial_force
            if scene.effects.fingertip_model == 'radial'
            else ft.parallel_normal_force
        )
        return law(d, th, scene.gripper.E) - f

    def residuals(self, scene, offsets) -> np.ndarray:
        return self.raw_residuals(scene, offsets)
