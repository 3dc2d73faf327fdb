"""The actuator experiment: the torque constants (effort = k · command) on synthetic truth.

Truth by construction: a short Table II run whose joint torques the actuators delivered
with k = (0.8, 1.15), so the drive was commanded torque / k
(:func:`soft_gripper.identify.synthetic.noisy_channels`), the efforts with 1 % noise;
identified from k = 1.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from soft_gripper.core.simulation import simulate
from soft_gripper.identify import actuator, estimate, parameters, static, synthetic
from soft_gripper.identify.api import IdentifyInputError, identify
from soft_gripper.io.scene_files import load_scene
from soft_gripper.io.series import RecordedSeries

K = np.array([0.8, 1.15])


@pytest.fixture(scope='module')
def run():
    scene = load_scene('table2')
    scene = dataclasses.replace(scene, motions=scene.motions[:2])
    return scene, simulate(scene)


def series(result, seed, k=K):
    ch = synthetic.noisy_channels(result, seed=seed, torque_constant=k)
    return RecordedSeries.from_channels(f'<seed {seed}>', ch)


def fit_k(result, seed):
    s = series(result, seed)
    e = actuator.ActuatorExperiment(s, static.settled_windows(s))
    return estimate.fit(None, [e], parameters.resolve(['torque_constants']))


def test_held_command_is_the_last_one_at_or_before_each_stamp():
    c = np.array([[1.0, 2.0], [3.0, 4.0]])
    got = actuator.held_command(np.array([-1.0, 0.0, 0.5, 1.0, 2.0]), np.array([0.0, 1.0]), c)
    np.testing.assert_array_equal(got[1:], [[1, 2], [1, 2], [3, 4], [3, 4]])
    assert np.all(np.isnan(got[0]))


def test_torque_constants_within_their_intervals_and_1_percent(run):
    _, result = run
    f = fit_k(result, seed=3)
    assert f.converged and not f.diagnoses, f.diagnoses
    lo, hi = f.ci95.T
    assert np.all((lo <= K) & (K <= hi)), (f.value, f.ci95)
    assert np.all(np.abs(f.value / K - 1) < 0.01)
    assert 0.5 < f.s2 < 2.0  # the per-sample noise model (1 % of the effort) fits


def test_95_percent_intervals_hold_the_truth_in_at_least_85_percent_of_20_draws(run):
    _, result = run
    hits = np.zeros(2)
    for seed in range(200, 220):
        lo, hi = fit_k(result, seed).ci95.T
        hits += (lo <= K) & (K <= hi)
    assert np.all(hits >= 17), hits


def test_identify_fits_them_beside_E_and_needs_the_commands(run):
    scene, result = run
    s = series(result, 4)
    ident = identify(scene, fit=['E', 'k_right', 'k_left'], series=[s])
    assert {e.name for e in ident.experiments} == {'static', 'actuator'}
    np.testing.assert_allclose(ident.fit.value[1:], K, rtol=0.01)
    bare = dataclasses.replace(s, t_cmd=np.zeros(0), command=np.zeros((0, 2)))
    with pytest.raises(IdentifyInputError, match='effort_controller/commands'):
        identify(scene, fit=['k_right'], series=[bare])
