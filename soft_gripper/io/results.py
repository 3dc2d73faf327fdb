"""Writers for run results: CSV samples and the fingertip-press table (Fig. 7).

The JSON schemas are produced by the result objects themselves
(``SimulationResult.to_json``, ``EquilibriumResult.to_json``) and
documented in ``docs/cli.md``.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from ..core import fingertip as ft
from ..core.simulation import SAMPLE_COLUMNS

#: CSV header units, one per sample column.
UNITS = {
    "t": "s",
    "x": "m",
    "y": "m",
    "theta": "rad",
    "theta1": "rad",
    "theta2": "rad",
    "dn1": "m",
    "dn2": "m",
    "dt1": "m",
    "dt2": "m",
    "xd": "m/s",
    "yd": "m/s",
    "thetad": "rad/s",
    "theta1d": "rad/s",
    "theta2d": "rad/s",
    "theta1_ref": "rad",
    "theta2_ref": "rad",
    "u1": "N*m",
    "u2": "N*m",
    "lam1H": "N",
    "lam2H": "N",
    "lam1N": "N",
    "lam2N": "N",
    "C1H": "m",
    "C2H": "m",
    "R1": "m",
    "R2": "m",
    "Fx_ext": "N",
    "Fy_ext": "N",
    "T": "J",
    "U": "J",
}


def write_csv(result, path) -> Path:
    """Write ``result.samples`` with a ``name[unit]`` header; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([f"{c}[{UNITS[c]}]" for c in SAMPLE_COLUMNS])
        for row in result.samples:
            w.writerow([repr(float(v)) for v in row])
    return path


def read_csv(path) -> tuple[list, np.ndarray]:
    """Read a CSV written by :func:`write_csv`: (column names, array (n, k))."""
    with Path(path).open() as fh:
        header = next(csv.reader(fh))
    names = [h.split("[")[0] for h in header]
    return names, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def press_table(scene) -> dict:
    """Forces of one fingertip pressed on a plane (Fig. 7) for both models.

    Returns
    -------
    dict
        ``{"d_m": [...], "theta_p_deg": [...], "parallel_N": [[...]],
        "radial_N": [[...]], "text": str}`` with force arrays of shape
        (len(d_m), len(theta_p_deg)).
    """
    d = np.asarray(scene.press_d)[:, None]
    th = np.asarray(scene.press_theta_p)[None, :]
    E = scene.gripper.E
    par = ft.parallel_normal_force(d, th, E)
    rad = ft.radial_force(d, th, E)
    lines = [
        f"fingertip pressed on a plane (E = {E:g} Pa): force (N) against theta_p (deg)",
        "theta_p "
        + " ".join(
            f"{'par d=' + format(v * 1e3, 'g') + 'mm':>14}"
            f"{'rad d=' + format(v * 1e3, 'g') + 'mm':>14}"
            for v in scene.press_d
        ),
    ]
    for j, t in enumerate(scene.press_theta_p):
        lines.append(
            f"{math.degrees(t):7.1f} "
            + " ".join(f"{par[i, j]:14.4f}{rad[i, j]:14.4f}" for i in range(len(scene.press_d)))
        )
    return {
        "d_m": list(scene.press_d),
        "theta_p_deg": [math.degrees(t) for t in scene.press_theta_p],
        "parallel_N": par.tolist(),
        "radial_N": rad.tolist(),
        "text": "\n".join(lines),
    }
