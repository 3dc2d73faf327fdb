"""The Table II scene (paper Fig. 14) under the paper's PID, against the predictor.

One run of the shipped scene (its own integrator settings) is shared by the tests of this module.
"""

import dataclasses
import math

import numpy as np
import pytest

from soft_gripper.core.equilibrium import EquilibriumSolver, NoEquilibrium
from soft_gripper.core.simulation import SETTLE_DWELL_S, simulate
from soft_gripper.io.scene_files import load_scene

FOLD_MOTION = 7  # docs/model.md §8: Table II motion 7 lies beyond the fold of minima


@pytest.fixture(scope="module")
def run():
    scene = load_scene("table2")
    return scene, simulate(scene)


def test_every_motion_settles_within_one_second(run):
    _, r = run
    assert len(r.motions) == 8
    for m in r.motions:
        # settled: within 0.01 deg of the motion's final angles from settle_time_s on, and
        # for at least SETTLE_DWELL_S before the motion ends -- inf otherwise, so this fails
        # for a motion still moving in its last 0.2 s (see the next test)
        assert m.settled, (m.index, m.settle_time_s)
        assert m.settle_time_s <= 1.0 - SETTLE_DWELL_S + 1e-9, (m.index, m.settle_time_s)
        assert m.t_end_s == pytest.approx(m.index * 1.0)


def test_a_motion_still_moving_at_its_end_has_not_settled():
    # Motion 1 of Table II cut to 0.3 s: its joints enter the 0.01 deg band at 0.28 s (the
    # full run above), so the band has not held for the 0.2 s dwell by 0.3 s.  Cut to 0.6 s,
    # it has, and the settle time is the full run's.
    scene = load_scene("table2")
    full = simulate(dataclasses.replace(scene, motions=scene.motions[:1]))
    short = simulate(
        dataclasses.replace(scene, motions=(dataclasses.replace(scene.motions[0], duration_s=0.3),))
    )
    assert not short.motions[0].settled and short.motions[0].to_json()["settle_time_s"] is None
    assert full.motions[0].settled and 0.2 < full.motions[0].settle_time_s < 0.5
    mid = simulate(
        dataclasses.replace(scene, motions=(dataclasses.replace(scene.motions[0], duration_s=0.6),))
    )
    assert mid.motions[0].settle_time_s == pytest.approx(full.motions[0].settle_time_s, abs=2e-3)


def test_proportional_offset_is_at_most_about_one_and_a_half_degrees(run, capsys):
    _, r = run
    offsets = np.array([np.degrees(m.theta - m.desired) for m in r.motions])
    with capsys.disabled():
        print("\nTable II offsets reached - desired (deg):")
        for m, o in zip(r.motions, offsets):
            print(f"  motion {m.index}: {o[0]:+.3f} {o[1]:+.3f}")
    # docs/model.md §7: (contact force x lever arm)/K_P ~ 0.4-1.5 deg with the paper's tiny K_I
    assert np.all(np.abs(offsets) <= 1.5)
    assert np.all(np.abs(offsets) >= 0.3)  # and it is really there (K_I is tiny)


def test_object_rotates_opposite_to_fingers_turning_the_same_way(run):
    _, r = run
    checked = 0
    for m in r.motions:
        th1, th2 = m.theta
        if th1 * th2 < 0:  # right ccw by th1, left ccw by -th2: same way when th1*th2 < 0
            assert np.sign(m.pose[2]) == -np.sign(th1), m.index
            checked += 1
    assert checked >= 4


def test_constraint_residuals_stay_small(run):
    _, r = run
    for m in r.motions:
        # Holonomic: Baumgarte relaxes violations within 1/alpha = 50 us, so the residual is
        # the integrator's local error, ~atol = 1e-9 m; 1e-8 m leaves a decade of margin.
        assert m.max_holonomic_residual < 1e-8, m.index
        # Rolling at velocity level (paper's form) cannot correct position drift (M14): it
        # accumulates the integration error of C^N; measured ~1e-10 m after 8 s.
        assert m.max_rolling_drift < 1e-8, m.index


def test_settled_pose_equals_the_predictors(run):
    scene, r = run
    pred = EquilibriumSolver(scene.gripper, scene.effects, scene.kappa())
    for m in r.motions:
        if m.index == FOLD_MOTION:
            # no minimum there: either no stationary point reachable (the fold is
            # reported) or a saddle, returned flagged -- never a pose as if it were a grasp
            try:
                e = pred.solve(*m.theta)
            except NoEquilibrium as ex:
                assert ex.quantity == "fold"
            else:
                assert not e.is_grasp and e.stability == "saddle"
            continue
        e = pred.solve(*m.theta)
        assert e.is_grasp, m.index
        # The dynamics settle exponentially (slowest mode ~0.1 s) and the run stops 0.6 s
        # after settling; the integrator tolerance and the rolling drift (< 1e-8 m) bound the
        # difference to ~1e-7 m.
        np.testing.assert_allclose(m.pose[:2], [e.x, e.y], atol=1e-6, err_msg=str(m.index))
        assert m.pose[2] == pytest.approx(e.theta, abs=1e-5), m.index


def test_motion7_creeps_beyond_the_fold(run):
    _, r = run
    t = r.column("t")
    sel = (t > 6.9) & (t <= 7.0)
    # the joints have settled, the object has not: it is still rotating at the motion's end
    assert np.abs(r.column("theta1d")[sel]).max() < 1e-3
    assert np.abs(r.column("thetad")[sel]).min() > 1e-4


def test_diagnostics_are_reported(run):
    _, r = run
    m2 = r.motions[1]
    # docs/model.md §9: settled ratio ~0.7, several times larger right after set-point steps
    assert 0.3 < r.motions[2].max_friction_ratio < 5
    assert m2.max_cap_edge_angle < math.pi / 2


def test_normal_forces_are_the_predictors_and_compressive_where_the_grasp_holds(run):
    scene, r = run
    pred = EquilibriumSolver(scene.gripper, scene.effects, scene.kappa())
    t = r.column("t")
    for m in r.motions:
        if m.index == FOLD_MOTION:
            # the fingertip pulls on the object after the step (the tension flag, docs/model.md §9)
            assert m.min_normal_force < -1.0 and m.tension
            continue
        # compressive over the whole motion (motion 1 starts at the undeformed contact: 0)
        assert m.min_normal_force >= -1e-9 and not m.tension, m.index
        # at the motion's end, lambda_H is the equilibrium's normal force for the reached
        # joint angles (an independent computation: Newton on the static pose); the joints
        # still creep by K_I (~1e-5 rad/s), measured differences <= 9e-5 N of ~40 N
        k = int(np.argmin(np.abs(t - m.t_end_s)))
        lam = [r.column("lam1H")[k], r.column("lam2H")[k]]
        e = pred.solve(*m.theta)
        np.testing.assert_allclose(lam, e.normal_force, atol=1e-3, err_msg=str(m.index))
