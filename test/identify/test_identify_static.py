"""The static experiment: the holding-torque law, E and encoder offsets from settled windows.

Ground truth by construction: a short Table II run of a perturbed scene (E × 1.3,
encoder offsets 0.3° / −0.2°), its channels with seeded realistic noise
(:mod:`soft_gripper.identify.synthetic`: 2¹⁶-count encoders, 1 % torque noise,
0.1 mm / 0.1° pose noise), identified from the Table I values.  No bag files here
(the bag path is test_identify_bags.py): the channels go straight into a
RecordedSeries, so twenty noise draws stay cheap.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from soft_gripper.core.equilibrium import EquilibriumSolver
from soft_gripper.core.simulation import simulate
from soft_gripper.identify import estimate, parameters, static, synthetic
from soft_gripper.io.scene_files import load_scene
from soft_gripper.io.series import RecordedSeries

OFFSETS = np.radians([0.3, -0.2])
E_FACTOR = 1.3


def _short(scene, n=4):
    return dataclasses.replace(scene, motions=scene.motions[:n])


@pytest.fixture(scope='module')
def base():
    return _short(load_scene('table2'))


@pytest.fixture(scope='module')
def truth(base):
    g = dataclasses.replace(base.gripper, E=base.gripper.E * E_FACTOR)
    scene = dataclasses.replace(base, gripper=g)
    return scene, simulate(synthetic.with_offsets(scene, OFFSETS))


def series_of(result, seed, offsets=OFFSETS):
    ch = synthetic.noisy_channels(result, seed=seed, offsets=offsets)
    return RecordedSeries.from_channels(f'<synthetic seed {seed}>', ch)


def fit_static(base, result, seed, names=('E', 'offsets'), use_pose=True):
    s = series_of(result, seed)
    exp = static.StaticExperiment(static.settled_windows(s), use_pose=use_pose, scene=base)
    return estimate.fit(base, [exp], parameters.resolve(names)), exp


def test_holding_torque_law_equals_the_pid_torque_of_a_simulated_hold(base):
    """u = ∂V/∂θ at the equilibrium against the PID's torque at the end of each settled
    hold of the dynamic run (another method: the integrated closed loop)."""
    r = simulate(base)
    solver = EquilibriumSolver(
        base.gripper, base.effects, base.kappa(), initial_pose=base.initial_pose
    )
    t = r.column('t')
    for m in r.motions:
        i = int(np.searchsorted(t, m.t_end_s)) - 2
        eq = solver.solve(r.column('theta1')[i], r.column('theta2')[i])
        u = static.holding_torques(solver, eq)
        np.testing.assert_allclose(
            u, [r.column('u1')[i], r.column('u2')[i]], atol=2e-4, err_msg=f'motion {m.index}'
        )
        assert np.all(np.abs(u) > 1.0)  # a real squeeze: the check is not 0 == 0


def test_settled_windows_are_the_holds(truth):
    scene, result = truth
    W = static.settled_windows(series_of(result, 0))
    assert len(W) == len(scene.motions)
    ends = scene.motion_starts() + [m.duration_s for m in scene.motions]
    for w, end in zip(W, ends):
        assert abs(w.t1 - end) < 2e-3 and w.n >= 150


def test_static_fit_recovers_E_and_the_offsets(base, truth):
    _, result = truth
    f, _ = fit_static(base, result, seed=1)
    want = np.array([base.gripper.E * E_FACTOR, *OFFSETS])
    assert f.converged and not f.diagnoses, f.diagnoses
    lo, hi = f.ci95.T
    assert np.all((lo <= want) & (want <= hi)), (f.value, f.ci95, want)
    assert abs(f.value[0] / want[0] - 1) < 0.05
    assert np.all(np.abs(f.value[1:] - want[1:]) < 0.05 * np.abs(want[1:]))
    assert 0.3 < f.s2 < 3.0  # residuals at the noise level


def test_E_only_is_biased_when_the_offsets_are_ignored(base, truth):
    """The offsets matter: leaving them out leaves residuals far above the noise."""
    _, result = truth
    f, _ = fit_static(base, result, seed=1, names=('E',))
    assert f.s2 > 20.0


def test_at_the_truth_the_residuals_are_at_the_noise_level(base, truth):
    scene, result = truth
    exp = static.StaticExperiment(static.settled_windows(series_of(result, 3)), scene=base)
    r = exp.residuals(scene, OFFSETS)
    assert 0.3 < np.mean(r**2) < 3.0
    r_table1 = exp.residuals(base, np.zeros(2))
    assert np.mean(r_table1**2) > 100 * np.mean(r**2)


def test_95_percent_intervals_hold_the_truth_in_at_least_85_percent_of_20_draws(base, truth):
    _, result = truth
    want = np.array([base.gripper.E * E_FACTOR, *OFFSETS])
    hits = np.zeros(3)
    n = 20
    for seed in range(100, 100 + n):
        f, _ = fit_static(base, result, seed=seed)
        lo, hi = f.ci95.T
        hits += (lo <= want) & (want <= hi)
    assert np.all(hits >= 0.85 * n), hits


def test_two_parameters_one_experiment_cannot_separate_are_not_identifiable(base):
    """One symmetric hold, efforts only: E and the object width both set the squeeze."""
    scene = dataclasses.replace(base, motions=base.motions[:1])
    result = simulate(scene)
    s = series_of(result, 5, offsets=(0.0, 0.0))
    exp = static.StaticExperiment(static.settled_windows(s), use_pose=False, scene=scene)
    f = estimate.fit(scene, [exp], parameters.resolve(['E', 'W_obj']))
    assert not np.any(f.identifiable)
    assert any('not separable' in d or 'not identifiable' in d for d in f.diagnoses)
    assert any('record settled holds at several set-points' in d for d in f.diagnoses)


def test_unknown_parameter_is_refused_with_the_list():
    with pytest.raises(parameters.UnknownParameter) as e:
        parameters.resolve(['E', 'stiffness'])
    assert 'stiffness' in str(e.value) and 'gripper.c_n (c_n)' in str(e.value)


def test_every_fittable_bound_is_the_validation_bound():
    import dataclasses as dc

    from soft_gripper.core.params import GripperParams

    meta = {f.name: f.metadata for f in dc.fields(GripperParams)}
    for p in parameters.FITTABLE:
        if p.scene_key:
            m = meta[p.scene_key.split('.')[1]]
            assert (p.lo, p.hi, p.unit) == (m['lo'], m['hi'], m['unit'])
        assert p.experiments and p.excite


def test_each_noise_draw_has_its_own_quantisation_error(truth):
    """Draws of one run re-draw the encoders' sub-count phase (their settled angles'
    quantisation errors differ), unless the phase is switched off; the readings stay on a
    grid of one count."""
    _, result = truth
    q = 2 * np.pi / synthetic.NOISE.encoder_counts
    fixed = synthetic.Noise(encoder_phase=False)
    pos = [synthetic.noisy_channels(result, seed=s)['position'] for s in (1, 2)]
    same = [synthetic.noisy_channels(result, seed=s, noise=fixed)['position'] for s in (1, 2)]
    assert not np.array_equal(pos[0], pos[1])
    np.testing.assert_array_equal(same[0], same[1])
    for p in pos + same:
        steps = np.diff(p, axis=0) / q
        np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    th = np.column_stack([result.column('theta1'), result.column('theta2')])
    assert np.max(np.abs(pos[0] - th)) <= 0.5 * q + 1e-12
