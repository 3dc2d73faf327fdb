"""The replay fit's 95 % intervals hold the truth as often as they claim (issue 20).

Synthetic ground truth: Table II's first two motions (2 s) of a gripper with the values
below, simulated once; each draw adds seeded sensor noise
(:func:`soft_gripper.identify.synthetic.noisy_channels`, seeds 0-19) and fits from
Table I through :func:`~soft_gripper.identify.api.identify` (the static and the replay
experiments).  Over the 20 draws each parameter's interval must hold the truth in >= 17
(85 %), and the RMS of (estimate - truth) / stderr must lie in [0.6, 1.5] (1 for exact
intervals; its sampling error over 20 draws is ~0.16).  Before the replay stopped
counting the static windows' samples a second time, the static windows' residuals were
whitened with their shared angle error, the residual variance took the effective count
and the efforts' noise scaled with the torque, E's RMS z was 1.60 (E, c_n, c_t) and 1.89
(E, b_joint, tau_c; 10 draws): docs/identification.md.  ~0.5-1 s CPU a fit.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from soft_gripper.core.simulation import simulate
from soft_gripper.identify import synthetic
from soft_gripper.identify.api import identify
from soft_gripper.io.scene_files import load_scene
from soft_gripper.io.series import RecordedSeries

DRAWS = 20
E_TRUE = 0.232e6 * 1.3
CASES = {
    'damping': {'E': E_TRUE, 'c_n': 180.0, 'c_t': 450.0},
    'friction': {'E': E_TRUE, 'b_joint': 0.1, 'tau_c': 0.05},
}


def draws(truth_values: dict, n: int = DRAWS):
    """(z (n, p), inside (n, p) bool, parameter names) of ``n`` noise draws of one run."""
    base = load_scene('table2')
    base = dataclasses.replace(base, motions=base.motions[:2])
    g = dataclasses.replace(base.gripper, **truth_values)
    run = simulate(dataclasses.replace(base, gripper=g))
    z, inside = [], []
    for seed in range(n):
        ch = synthetic.noisy_channels(run, seed=seed)
        s = RecordedSeries.from_channels(f'<seed {seed}>', ch)
        f = identify(base, fit=list(truth_values), series=[s]).fit
        assert f.converged, f.diagnoses
        want = np.array([truth_values[p.name.split('.')[1]] for p in f.params])
        z.append((f.value - want) / f.stderr)
        lo, hi = f.ci95.T
        inside.append((lo <= want) & (want <= hi))
    return np.array(z), np.array(inside), [p.name for p in f.params]


@pytest.mark.parametrize('case', sorted(CASES))
def test_over_20_draws_each_interval_holds_the_truth_in_85_percent(case):
    z, inside, names = draws(CASES[case])
    zrms = np.sqrt(np.mean(z**2, 0))
    held = inside.sum(0)
    print(f'\n{case}: {names}\nRMS z {np.round(zrms, 2)}, truth inside {held} of {DRAWS}')
    assert np.all(held >= 0.85 * DRAWS), dict(zip(names, held))
    assert np.all((0.6 <= zrms) & (zrms <= 1.5)), dict(zip(names, zrms))
