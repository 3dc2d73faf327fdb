"""Joint friction identified by the replay experiment, and ``identify --prescribed``.

Truth: Table II's first two motions (2 s) with E × 1.3 and joint friction b_joint =
0.1 N·m·s/rad, tau_c = 0.05 N·m (docs/model.md M10′), recorded with seeded noise
(:mod:`soft_gripper.identify.synthetic`); identified from the Table I values (no
friction) through the ``identify`` command.  The friction law's sign and slope are
checked independently (against the hand-written torque and central differences) in
``test/core/test_joint_friction.py``; here the fit must find it back.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json

import numpy as np
import pytest
import yaml
from deps import require

require('rosbags')

from test_identify_replay import _scene_file  # noqa: E402  (a base scene of given motions)

from soft_gripper import cli  # noqa: E402
from soft_gripper.core.simulation import simulate  # noqa: E402
from soft_gripper.identify import synthetic  # noqa: E402
from soft_gripper.identify.api import identify  # noqa: E402
from soft_gripper.io.scene_files import load_scene  # noqa: E402
from soft_gripper.io.series import RecordedSeries, read_series  # noqa: E402

TRUTH = {'E': 0.232e6 * 1.3, 'b_joint': 0.1, 'tau_c': 0.05}
TOPIC = '/object_pose/simulated'


def from_channels(seed, ch):
    return RecordedSeries.from_channels(f'<seed {seed}>', ch)


def _cli(argv):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = cli.main(argv)
    return rc, buf.getvalue()


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('friction')
    base_path = _scene_file(tmp, [[6, 6], [20, -10]])
    base = load_scene(base_path)
    truth = dataclasses.replace(base, gripper=dataclasses.replace(base.gripper, **TRUTH))
    synthetic.record_synthetic(truth, tmp / 'bag', seed=11)  # test_identify_replay's seed
    return base, base_path, tmp / 'bag'


def test_friction_is_identified_within_its_interval_and_5_percent(recorded):
    base, base_path, bag = recorded
    fitted_path = bag.parent / 'fitted.yaml'
    rc, out = _cli(
        ['identify', str(bag), '--scene', str(base_path), '--fit', 'E,b_joint,tau_c']
        + ['--pose-topic', TOPIC, '--json', '--out-scene', str(fitted_path)]
    )
    out = json.loads(out)
    assert rc == 0, out['diagnoses']
    assert [p['name'] for p in out['parameters']] == [
        'gripper.E',
        'gripper.b_joint',
        'gripper.tau_c',
    ]
    for p in out['parameters']:
        want = TRUTH[p['name'].split('.')[1]]
        lo, hi = p['ci95']
        assert lo <= want <= hi, p
        assert abs(p['value'] / want - 1) < 0.05, p
        assert p['identifiable'], p
        assert p['start'] == getattr(base.gripper, p['name'].split('.')[1])
    assert 0.5 < out['residual_variance'] < 2.0
    # the fitted scene carries the friction as scene keys, as simulate and gripper_sim load it
    fitted = load_scene(fitted_path).gripper
    values = {p['name']: p['value'] for p in out['parameters']}
    assert fitted.b_joint == values['gripper.b_joint'] and fitted.tau_c == values['gripper.tau_c']


def test_over_10_noise_draws_the_friction_errors_stay_within_what_the_docs_state():
    # the accuracy docs/identification.md states (printed with -s): over 10 draws of one
    # run, b_joint within 5 % and tau_c within 16 % of the truth in every draw, and the
    # errors' RMS in units of their standard errors below 1.6 (measured: 1.19 and 1.10;
    # 1 would be exact, and the RMS of 10 draws scatters by ~0.2; the coverage over 20
    # draws is test_identify_coverage.py's)
    base = load_scene('table2')
    base = dataclasses.replace(base, motions=base.motions[:2])
    truth = dataclasses.replace(base, gripper=dataclasses.replace(base.gripper, **TRUTH))
    run = simulate(truth)
    rel, z = [], []
    for seed in range(10):
        ch = synthetic.noisy_channels(run, seed=seed)
        f = identify(base, fit=['E', 'b_joint', 'tau_c'], series=[from_channels(seed, ch)]).fit
        want = np.array([TRUTH[p.name.split('.')[1]] for p in f.params])
        rel.append(f.value / want - 1)
        z.append((f.value - want) / f.stderr)
    rel, z = np.array(rel), np.array(z)
    zrms = np.sqrt(np.mean(z**2, 0))
    print('\nrelative error (E, b_joint, tau_c) per draw:\n', np.round(rel, 4))
    print('RMS of error / stderr:', np.round(zrms, 2))
    print('draws with the truth in the 95 % interval:', np.sum(np.abs(z) < 1.96, 0))
    assert np.all(np.abs(rel[:, 1]) < 0.05) and np.all(np.abs(rel[:, 2]) < 0.16), rel
    assert np.all(zrms[1:] < 1.6), zrms


def test_with_the_inertia_as_well_a_2_s_bag_cannot_pin_the_inertia(recorded):
    # I_f and b_joint both slow the fingers' response to a step (correlation ~0.75 here):
    # from 2 s of data the inertia's interval exceeds ±50 % and it is reported as not
    # identifiable, while both friction terms stay in their intervals
    base, _, bag = recorded
    s = read_series(bag, pose_topic=TOPIC)
    ident = identify(base, fit=['E', 'I_f', 'b_joint', 'tau_c'], series=[s])
    f = ident.fit
    by = {p.name: i for i, p in enumerate(f.params)}
    assert not f.identifiable[by['gripper.I_f']]
    assert any('gripper.I_f is not identifiable' in d for d in f.diagnoses)
    for name in ('b_joint', 'tau_c'):
        lo, hi = f.ci95[by[f'gripper.{name}']]
        assert lo <= TRUTH[name] <= hi, (name, f.value, f.ci95)


def test_the_prescribed_replay_refuses_the_friction_through_the_cli(recorded, capsys):
    _, base_path, bag = recorded
    rc, _ = _cli(
        ['identify', str(bag), '--scene', str(base_path), '--fit', 'c_t,b_joint']
        + ['--pose-topic', TOPIC, '--prescribed']
    )
    assert rc == 2
    err = capsys.readouterr().err
    assert 'gripper.b_joint: the prescribed replay does not identify it' in err
    assert 'without --prescribed' in err


def test_identify_prescribed_fits_through_the_cli(tmp_path):
    # a grasp and an asymmetric step that rolls the object (c_t × 1.5), 0.75 s each (the
    # prescribed replay runs on Python BDF); the table says which experiment ran, and the
    # exit code follows the diagnosis
    base_path = _scene_file(tmp_path, [[6, 6], [20, -10]])
    data = yaml.safe_load(base_path.read_text())
    data['schedule']['hold_s'] = 0.75
    base_path.write_text(yaml.safe_dump(data))
    base = load_scene(base_path)
    truth = dataclasses.replace(
        base, gripper=dataclasses.replace(base.gripper, c_t=1.5 * base.gripper.c_t)
    )
    synthetic.record_synthetic(truth, tmp_path / 'bag', seed=2)
    rc, out = _cli(
        ['identify', str(tmp_path / 'bag'), '--scene', str(base_path), '--fit', 'c_t']
        + ['--pose-topic', TOPIC, '--prescribed']
    )
    print('\n' + out)
    assert 'experiments: prescribed' in out.splitlines()[0], out
    (row,) = [ln for ln in out.splitlines() if ln.startswith('gripper.c_t')]
    fitted, lo, hi = (float(row.split()[i]) for i in (2, 4, 5))
    assert rc == (0 if row.endswith('yes') else 1), out
    assert lo <= 450.0 <= hi, row
    assert abs(fitted - 450.0) < abs(300.0 - 450.0), row
    assert np.isfinite(fitted)
