"""The open-loop predictor (docs/model.md §8): stationarity, stability, fold, validity."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from soft_gripper.core.dynamics import Inputs, PinchSystem
from soft_gripper.core.equilibrium import (
    FOLD_TOL_RAD,
    RESIDUAL_TOL,
    EquilibriumSolver,
    NoEquilibrium,
    solve_equilibrium,
)
from soft_gripper.core.params import Effects, GripperParams

P = GripperParams()
R = math.radians


def static_forces(res, effects=Effects()):
    """Generalised forces of the dynamics at the predicted state, zero velocity.

    An independent check: the dynamics' own f + Phi^T lam with lam = dU/dd must vanish
    on the pose rows at an equilibrium.
    """
    sysm = PinchSystem(P, dataclasses.replace(effects, controller="none"))
    q9 = [res.x, res.y, res.theta, res.theta1, res.theta2, *res.dn, *res.dt]
    y = sysm.state_from_full(q9)
    ev = sysm.evaluate(0.0, y, Inputs(torque=np.zeros(2)))
    return ev.qdd[:3] * np.array([P.m, P.m, P.I_obj])


def test_symmetric_grasp_is_a_centred_minimum():
    r = solve_equilibrium(R(6), R(6))
    assert r.is_grasp and r.stability == "minimum" and r.converged
    assert r.x == pytest.approx(0, abs=1e-15) and r.theta == pytest.approx(0, abs=1e-15)
    # vertical balance: the two tangential forces carry the weight (theta_p = 6 deg, so the
    # contact normals tilt; the sum of the pose-row forces must vanish)
    np.testing.assert_allclose(static_forces(r), 0, atol=1e-9)
    assert np.all(r.hessian_eigenvalues > 0)


@pytest.mark.parametrize("deg", [(20, -10), (-2, 13), (-7, 17), (17, -7), (5, 5), (10, 2)])
def test_equilibrium_balances_the_dynamics_forces(deg):
    r = EquilibriumSolver().solve(R(deg[0]), R(deg[1]))
    assert r.converged and r.residual < RESIDUAL_TOL
    # N and N m: the residual tolerance of the solver plus rounding of ~50 N forces
    np.testing.assert_allclose(static_forces(r), 0, atol=1e-8)


def test_object_rotates_opposite_to_the_fingers():
    # both fingers counter-clockwise (theta1 up, theta2 down): object clockwise (Fig. 9c)
    assert EquilibriumSolver().solve(R(16), R(-4)).theta < 0
    assert EquilibriumSolver().solve(R(-4), R(16)).theta > 0


def test_warm_start_takes_fewer_iterations():
    # Newton converges quadratically: started from the neighbouring grasp 0.1 deg away it
    # needs strictly fewer iterations than from the default start (measured 3 vs 8).  (From
    # (6, 6) to (8, 4.5) both take 4: there warm and cold starts are equally far.)
    s = EquilibriumSolver()
    s.solve(R(-2), R(13))
    cold = EquilibriumSolver().solve(R(-2.1), R(13.1))
    warm = s.solve(R(-2.1), R(13.1))
    assert warm.iterations < cold.iterations
    assert warm.pose == pytest.approx(cold.pose, abs=1e-9)  # the same grasp


def test_fold_beyond_table2_motion7_is_reported():
    # docs/model.md §8: with sigma = -1 the branch of minima ends near D = 17.6-19.5 deg for
    # mean angles 3-6 deg; Table II motion 7 (D = 20 deg) lies beyond it
    with pytest.raises(NoEquilibrium) as ei:
        EquilibriumSolver().solve(R(-15), R(25))
    e = ei.value
    assert e.quantity == "fold"
    assert "no stable grasp" in str(e)
    # Where the fold is, located independently: bisection on "is a grasp" with fresh
    # solvers at mean angle 5 deg, from D = 17.5 deg (a minimum, next test) to D = 20 deg
    # (motion 7).  The reported bracket (last minimum, first rejected step; bisected to
    # FOLD_TOL_RAD) must overlap this one; both lie in docs/model.md §8's 17.6-19.5 deg.
    # (test_equilibrium_fold.py checks the bracket against the extended system's fold.)
    lo, hi = 17.5, 20.0
    while hi - lo > 1e-3:
        D = 0.5 * (lo + hi)
        try:
            grasp = EquilibriumSolver().solve(R(5 - D), R(5 + D)).is_grasp
        except NoEquilibrium:
            grasp = False
        lo, hi = (D, hi) if grasp else (lo, D)
    last, first_rejected = math.degrees(e.value), math.degrees(e.limit)
    assert last <= first_rejected <= last + math.degrees(FOLD_TOL_RAD)
    assert last <= hi and first_rejected >= lo, (last, first_rejected, lo, hi)
    assert 17.6 <= last and hi <= 19.5


def test_just_before_the_fold_there_is_a_minimum():
    r = EquilibriumSolver().solve(R(5 - 17.5), R(5 + 17.5))
    assert r.is_grasp


def test_contact_lost_is_refused_with_the_fingertip_named():
    with pytest.raises(NoEquilibrium) as ei:
        EquilibriumSolver().solve(R(-3), R(-3))  # fingers open: nothing holds the object
    assert ei.value.quantity == "no_contact", str(ei.value)
    with pytest.raises(NoEquilibrium) as ei:
        EquilibriumSolver().solve(math.nan, 0.1)


def test_fingertips_that_only_touch_are_refused_not_a_neutral_grasp():
    """At (0, 0) deg the default geometry is the undeformed contact (Table I: y = 76.2 mm is
    where both caps touch the faces, dn = 0): nothing squeezes the object. Newton's stationary
    point there hangs the object on tangential springs stretched ~1e11 m; it must be refused
    as no squeeze, naming the fingertip, not returned as a "neutral" equilibrium."""
    with pytest.raises(NoEquilibrium) as ei:
        EquilibriumSolver().solve(0.0, 0.0)
    e = ei.value
    assert e.quantity == "dn" and e.fingertip in ("right", "left")
    assert abs(e.value) < 1e-15 and "only touches" in str(e), str(e)
    assert str(e).count("no equilibrium at") == 1, str(e)


def test_a_symmetric_squeeze_too_light_to_hold_is_said_so_not_a_zero_width_fold():
    """At 0.3 deg both fingers press ~0.4 mm: the symmetric stationary point is a saddle (the
    object tips; its Hessian has a negative eigenvalue). When Newton from a far guess fails, the continuation
    starts there: the refusal is "the symmetric grasp is already a saddle", not a fold
    "between (0.3, 0.3) and (0.3, 0.3) deg"."""
    s = EquilibriumSolver()
    res = s.solve(R(0.3), R(0.3))
    assert res.stability == "saddle" and res.hessian_eigenvalues.min() < 0
    s.reset()
    with pytest.raises(NoEquilibrium) as ei:
        s.solve(R(0.3), R(0.3), guess=(0.02, 0.07, 0.0))
    assert ei.value.quantity == "stability", str(ei.value)
    assert "already a saddle" in str(ei.value) and "fold" not in str(ei.value)
    # where the symmetric grasp starts to hold (docs/model.md §8): a regression value,
    # 0.717 deg from bisection on this stability, bracketed here
    for deg, kind in ((0.70, "saddle"), (0.73, "minimum")):
        s.reset()
        assert s.solve(R(deg), R(deg)).stability == kind, deg


def test_without_tangential_deformation_the_orientation_is_fixed_by_rolling():
    """Without d_t, (M4') fix the pose to a curve; the orientation on it does not depend on the
    fingertip law (parallel without d_t and radial give the same theta) -- the paper's §II.B
    statement that solving the rolling constraints at fixed joints gives a constant orientation."""
    a = EquilibriumSolver(effects=Effects(tangential_deformation=False)).solve(R(2), R(10))
    b = EquilibriumSolver(effects=Effects(fingertip_model="radial")).solve(R(2), R(10))
    assert a.is_grasp and b.is_grasp
    assert a.theta == pytest.approx(b.theta, abs=1e-9)
    assert a.x != pytest.approx(b.x, abs=1e-6)  # the laws differ, the poses do too
    np.testing.assert_array_equal(a.dt, [0, 0])


def test_without_tangential_deformation_the_slope_is_steeper():
    # Fig. 11: theta_obj against x_obj is steeper without tangential deformation
    def slope(eff):
        s = EquilibriumSolver(effects=eff)
        pts = [s.solve(R(6 - D), R(6 + D)) for D in (0, 2, 4, 6)]
        x = [p.x for p in pts]
        th = [p.theta for p in pts]
        return np.polyfit(x, th, 1)[0]

    with_t, without_t = slope(Effects()), slope(Effects(tangential_deformation=False))
    assert without_t > with_t * 1.1


def test_as_printed_coupling_gives_a_different_pose():
    a = EquilibriumSolver().solve(R(-2), R(13))
    b = EquilibriumSolver(effects=Effects(tangential_coupling="as_printed")).solve(R(-2), R(13))
    assert a.is_grasp and b.is_grasp
    assert abs(math.degrees(a.theta - b.theta)) > 1.0  # ~2.9 deg apart (measured)


@settings(max_examples=40, deadline=None)
@given(mean=st.floats(2.0, 8.0), D=st.floats(-12.0, 12.0))
def test_equilibrium_residual_small_across_the_valid_range(mean, D):
    s = EquilibriumSolver()
    try:
        r = s.solve(R(mean - D), R(mean + D))
    except NoEquilibrium as e:
        # only the documented reasons
        assert e.quantity in ("dn", "cap_edge_angle", "fold")
        return
    assert r.converged and r.residual < RESIDUAL_TOL
    assert np.all(r.dn > 0) and np.all(r.dn < P.a)
    np.testing.assert_allclose(static_forces(r), 0, atol=1e-8)
    if r.is_grasp:
        assert np.all(r.hessian_eigenvalues > 0)


def test_to_json_schema():
    d = solve_equilibrium(R(6), R(6)).to_json()
    for k in ("x_m", "y_m", "theta_obj_rad", "dn_m", "dt_m", "converged", "iterations"):
        assert k in d
    assert len(d["dn_m"]) == len(d["dt_m"]) == 2
