"""The replay experiment end to end: a perturbed scene's noisy bag → identify → fitted scene.

Truth: Table II's first two motions with E × 1.3, c_n × 0.6, c_t × 1.5, the fingers'
inertia I_f × 2 and a 0.3° zero offset of the right encoder, recorded with seeded noise
(:mod:`soft_gripper.identify.synthetic`) into a bag on ``/object_pose/simulated``;
identified from the Table I values through the ``identify`` command (``--json``,
``--out-scene``).  The fitted scene then predicts held-out motions (other set-points,
not in the bag) to the noise level, where the Table I scene does not.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import yaml
from deps import require

require('rosbags')

from soft_gripper import cli  # noqa: E402
from soft_gripper.core.scene import Motion  # noqa: E402
from soft_gripper.core.simulation import simulate  # noqa: E402
from soft_gripper.identify import replay, static, synthetic  # noqa: E402
from soft_gripper.io.scene_files import config_dir, load_scene  # noqa: E402
from soft_gripper.io.series import read_series  # noqa: E402

FACTORS = {'E': 1.3, 'c_n': 0.6, 'c_t': 1.5, 'I_f': 2.0}
OFFSETS = np.array([math.radians(0.3), 0.0])
POSE_NOISE_M = synthetic.NOISE.pose_m


def _scene_file(tmp, motions_deg):
    data = yaml.safe_load((config_dir() / 'scenes' / 'table2.yaml').read_text())
    data['schedule']['motions_deg'] = motions_deg
    path = tmp / 'base.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def _perturbed(scene):
    g = scene.gripper
    return dataclasses.replace(
        scene, gripper=dataclasses.replace(g, **{k: getattr(g, k) * f for k, f in FACTORS.items()})
    )


@pytest.fixture(scope='module')
def fitted(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('replay')
    base_path = _scene_file(tmp, [[6, 6], [20, -10]])
    base = load_scene(base_path)
    truth = _perturbed(base)
    synthetic.record_synthetic(truth, tmp / 'bag', seed=11, offsets=OFFSETS)
    out_scene = tmp / 'fitted.yaml'
    argv = [
        'identify',
        str(tmp / 'bag'),
        '--scene',
        str(base_path),
        '--fit',
        'E,c_n,c_t,I_f,offsets',
        '--pose-topic',
        '/object_pose/simulated',
        '--out-scene',
        str(out_scene),
        '--json',
    ]
    return base, truth, tmp, out_scene, argv


@pytest.fixture(scope='module')
def result(fitted):
    import contextlib
    import io

    base, truth, tmp, out_scene, argv = fitted
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = cli.main(argv)
    return rc, json.loads(buf.getvalue())


def test_json_has_the_documented_keys(result):
    rc, out = result
    assert rc == 0, out['diagnoses']
    for key in (
        'parameters',
        'covariance',
        'correlation',
        'residual_rms',
        'evaluations',
        'wall_s',
        'diagnoses',
        'scene',
    ):
        assert key in out
    names = [p['name'] for p in out['parameters']]
    assert names == [
        'gripper.E',
        'gripper.c_n',
        'gripper.c_t',
        'gripper.I_f',
        'joint_offset.right',
        'joint_offset.left',
    ]
    assert out['covariance']['names'] == names == out['correlation']['names']
    assert np.allclose(np.diag(out['correlation']['matrix']), 1.0)
    for p in out['parameters']:
        assert set(p) >= {'name', 'value', 'stderr', 'ci95', 'unit', 'identifiable'}
    assert set(out['experiments']) == {'static', 'replay'}


def test_each_parameter_is_in_its_interval_and_near_the_truth(fitted, result):
    base, truth, *_ = fitted
    _, out = result
    want = {f'gripper.{k}': getattr(truth.gripper, k) for k in FACTORS}
    want.update({'joint_offset.right': OFFSETS[0], 'joint_offset.left': OFFSETS[1]})
    for p in out['parameters']:
        lo, hi = p['ci95']
        assert lo <= want[p['name']] <= hi, p
        assert p['identifiable'], p
        if p['name'] == 'joint_offset.left':  # truth 0: an absolute test
            assert abs(p['value']) < math.radians(0.01)
        elif p['name'] != 'gripper.I_f':
            assert abs(p['value'] / want[p['name']] - 1) < 0.05, p
    # the fingers' inertia is weakly excited by a 2 s bag: ~12 % standard error;
    # its interval holds the truth (above) and it moved from the start toward it
    (pI,) = [p for p in out['parameters'] if p['name'] == 'gripper.I_f']
    assert abs(pI['value'] - want['gripper.I_f']) < abs(base.gripper.I_f - want['gripper.I_f'])


def test_at_the_truth_the_replay_residuals_are_at_the_noise_level(fitted):
    base, truth, tmp, *_ = fitted
    s = read_series(tmp / 'bag', pose_topic='/object_pose/simulated')
    exp = replay.ReplayExperiment(base, s, static.settled_windows(s))
    r = exp.residuals(truth, OFFSETS).reshape(-1, len(replay.CHANNELS))
    ms = np.mean(r**2, axis=0)
    assert np.all(ms < 2.0), dict(zip(replay.CHANNELS, ms))
    assert np.mean(r**2) > 0.5
    r0 = exp.residuals(base, np.zeros(2))
    assert np.mean(r0**2) > 10 * np.mean(r**2)


def test_the_fitted_scene_predicts_held_out_motions_to_the_noise_level(fitted, result):
    base, truth, tmp, out_scene, _ = fitted
    fitted_scene = load_scene(out_scene)  # what simulate/predict/the nodes load
    held = [Motion(tuple(math.radians(v) for v in m), 1.0) for m in ([8, 8], [-2, 13], [-10, 20])]

    def pose(scene):
        r = simulate(dataclasses.replace(scene, motions=tuple(held)))
        return np.column_stack([r.column('x'), r.column('y')])

    p_true, p_fit, p_tab = pose(truth), pose(fitted_scene), pose(base)
    err_fit = np.sqrt(np.mean((p_fit - p_true) ** 2))
    err_tab = np.sqrt(np.mean((p_tab - p_true) ** 2))
    assert err_fit < 0.2 * POSE_NOISE_M, err_fit
    assert err_tab > POSE_NOISE_M, err_tab


def test_the_fitted_scene_file_runs_predict_unchanged(fitted, result, capsys):
    *_, out_scene, _ = fitted
    assert cli.main(['predict', '--angles-deg', '6', '6', '--scene', str(out_scene)]) == 0
    assert 'minimum' in capsys.readouterr().out


def test_the_fit_at_the_replay_tolerance_equals_the_fit_at_a_tight_one(fitted):
    # the forward runs' loose tolerance (REPLAY_RTOL, with its finite-difference step) is a
    # speed choice: it must not move the estimate by more than a small part of its stderr
    from soft_gripper.identify import estimate, parameters

    base, truth, tmp, *_ = fitted
    s = read_series(tmp / 'bag', pose_topic='/object_pose/simulated')
    W = static.settled_windows(s)
    P = parameters.resolve(['E', 'c_n', 'c_t', 'offsets'])
    fits = []
    for rtol, step in ((replay.REPLAY_RTOL, replay.REPLAY_DIFF_STEP), (1e-6, 1e-4)):
        exps = [
            static.StaticExperiment(W, scene=base),
            replay.ReplayExperiment(base, s, W, rtol=rtol),
        ]
        fits.append(estimate.fit(base, exps, P, diff_step=step))
    loose, tight = fits
    assert loose.converged and tight.converged
    z = (loose.value - tight.value) / tight.stderr
    assert np.all(np.abs(z) < 0.05), dict(zip([p.name for p in P], z))
    assert np.allclose(loose.stderr, tight.stderr, rtol=0.02)


def _closed_loop_truth(fitted):
    base, truth, *_ = fitted
    return truth, simulate(synthetic.with_offsets(truth, np.zeros(2)))


def test_sampled_joint_motion_follows_the_schedule_it_was_sampled_from(fitted):
    # closed form: the scene's minimum-jerk ramps, sampled at 1 kHz without noise
    base, *_ = fitted
    t = np.arange(0.0, base.duration_s + 1e-9, 1e-3)
    J = np.array([base.joint_schedule(float(x)) for x in t])
    m = replay.SampledJointMotion(t, J[:, :2])
    tm = t[:-1] + 5e-4
    got = np.array([m(float(x)) for x in tm])
    want = np.array([base.joint_schedule(float(x)) for x in tm])
    err = np.max(np.abs(got - want), axis=0)
    scale = np.max(np.abs(want), axis=0)
    assert np.all(err[:2] < 0.05 * 2 * np.pi / synthetic.NOISE.encoder_counts), err
    assert np.all(err[2:4] < 1e-3 * scale[2:4]), (err, scale)
    # the jerk jumps at both ends of a ramp: within ~2 % of the peak over one knot span
    assert np.all(err[4:] < 3e-2 * scale[4:]), (err, scale)


def test_prescribed_replay_of_the_true_angles_is_the_closed_loop_run(fitted):
    # another method: the closed-loop run's own joint angles, prescribed, move the object
    # as the closed loop did, to a small part of the pose noise (measured: 10 um RMS, a
    # y offset of ~4 um from the first milliseconds on, whose impact transient the 10 ms
    # knots of the spline do not follow and the tangential contact state keeps)
    truth, run = _closed_loop_truth(fitted)
    t = run.column('t')
    th = np.column_stack([run.column('theta1'), run.column('theta2')])
    m = replay.SampledJointMotion(t, th)
    eff = dataclasses.replace(truth.effects, finger_dynamics=False, controller='none')
    pre = simulate(
        dataclasses.replace(truth, effects=eff), integrator='bdf', rtol=1e-6, joint_motion=m
    )
    d = np.column_stack([pre.column(c) - run.column(c) for c in ('x', 'y')])
    assert np.sqrt(np.mean(d**2)) < 0.2 * POSE_NOISE_M, np.sqrt(np.mean(d**2))
    with pytest.raises(ValueError, match='finger_dynamics: true'):
        simulate(truth, joint_motion=m)
