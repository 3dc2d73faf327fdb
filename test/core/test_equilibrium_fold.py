"""The predictor up to the fold (docs/model.md §8): step-controlled continuation, the bisected
fold, and the no-contact refusal (issue 17).

Independent references, written here and not taken from the solver under test:

* the *true* fold, a root of the extended system ∇V = 0, ∇²V v = 0, |v| = 1 in
  (x, y, θ, D, v) at fixed mean angle θ̄ (the saddle-node condition itself, solved by
  ``scipy.optimize.root``; no continuation, no bisection);
* the minimum near the fold, reached by ``scipy.optimize.root`` on the gradient stepped along
  the branch in small steps from a clearly stable grasp (D = 19°, smallest Hessian
  eigenvalue ≈ 6 against ≈ 1e3 at the fold's other modes), each step checked positive
  definite;
* the contact angle, a bracketed root (``brentq``) of the normal constraint (M3) of
  :func:`kinematics.constraints` at the upright centred pose.
"""

import functools
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import scipy.optimize as scipy_optimize
from deps import require

require("hypothesis")
from hypothesis import HealthCheck, example, given, settings  # noqa: E402
from hypothesis import strategies as st

from soft_gripper.core.equilibrium import (  # noqa: E402
    FOLD_TOL_RAD,
    RESIDUAL_TOL,
    EquilibriumSolver,
    NoEquilibrium,
)
from soft_gripper.core.kinematics import constraints  # noqa: E402
from soft_gripper.core.params import Effects, GripperParams  # noqa: E402

R = math.radians
P = GripperParams()
#: the gradient and Hessian of V, from the readable reference code
MODEL = EquilibriumSolver(P, Effects(), fast=False)


def gradient(theta_bar, D, z):
    F, J, _ = MODEL.residual_and_jacobian(theta_bar - D, theta_bar + D, np.asarray(z, float))
    return F, J


def stepped_minimum(theta_bar, D_target, D_from=R(19.0), step=R(0.01)):
    """The minimum at (θ̄ − D, θ̄ + D) by root-finding on ∇V, stepped from D_from in small steps.

    Each root starts from the previous one (a stable neighbour) and must be positive definite.
    """
    z = (
        EquilibriumSolver(P, Effects(), fast=False)
        .solve(theta_bar - D_from, theta_bar + D_from)
        .pose
    )
    Ds = np.arange(D_from, D_target, step)[1:].tolist() + [D_target]
    for D in Ds:
        sol = scipy_optimize.root(
            lambda v: gradient(theta_bar, D, v), z, jac=True, method="hybr", options={"xtol": 1e-13}
        )
        # (hybr may stop at "xtol too small" once at rounding: judge by the residual)
        assert np.max(np.abs(gradient(theta_bar, D, sol.x)[0])) < 1e-8, (
            math.degrees(D),
            sol.message,
        )
        assert np.max(np.abs(sol.x - z)[:2]) < 1e-3, "a jump: left the branch"
        z = sol.x
        assert np.all(np.linalg.eigvalsh(gradient(theta_bar, D, z)[1]) > 0), math.degrees(D)
    # polish: Newton on the analytic Jacobian to rounding
    for _ in range(3):
        F, J = gradient(theta_bar, D_target, z)
        z = z - np.linalg.solve(J, F)
    return z


#: How well the extended system's root D* is known (rad): solved to a relative xtol of 1e-13
#: (~3e-14 rad at D = 0.34 rad); targets closer to D* than this cannot be told apart from it.
DSTAR_ACCURACY = 1e-11


@functools.lru_cache(maxsize=None)
def true_fold(theta_bar_deg):
    """Half-difference D* (rad) of the saddle-node fold at mean angle θ̄ (extended system)."""
    tb = R(theta_bar_deg)
    D0 = R(19.49 if theta_bar_deg == 3.0 else 18.15)
    z0 = stepped_minimum(tb, D0, D0 - R(0.5))
    w, V = np.linalg.eigh(gradient(tb, D0, z0)[1])
    v0 = V[:, 0]

    def ext(u):
        z, D, v = u[:3], u[3], u[4:]
        F, H = gradient(tb, D, z)
        return np.concatenate([F, H @ v, [v @ v - 1.0]])

    sol = scipy_optimize.root(
        ext, np.concatenate([z0, [D0], v0]), method="hybr", options={"xtol": 1e-13}
    )
    assert np.max(np.abs(ext(sol.x))) < 1e-7, sol.message
    z, D = sol.x[:3], sol.x[3]
    H = gradient(tb, D, z)[1]
    ev = np.linalg.eigvalsh(H)
    assert abs(ev[0]) < 1e-6 * ev[-1] and ev[1] > 0, ev  # a simple zero eigenvalue
    assert D > D0
    return float(D)


def predict(*args):
    env = dict(os.environ, PYTHONPATH=os.getcwd())
    return subprocess.run(
        [sys.executable, "-m", "soft_gripper.cli", "predict", *args],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )


@pytest.mark.parametrize("angles", [(-16.467, 22.467), (-16.447, 22.447)])
def test_table1_points_just_below_the_fold_are_stable_grasps(angles):
    """Issue 17: these exited 1 ("stability: saddle") with the fixed 40-step continuation."""
    r = predict("--angles-deg", *map(str, angles), "--json")
    assert r.returncode == 0, r.stdout + r.stderr
    d = json.loads(r.stdout)
    assert d["is_grasp"] and d["stability"] == "minimum"
    tb, D = R(0.5 * (angles[0] + angles[1])), R(0.5 * (angles[1] - angles[0]))
    assert D < true_fold(3.0)  # before the fold, by the extended system
    z = stepped_minimum(tb, D)
    np.testing.assert_allclose([d["x_m"], d["y_m"]], z[:2], rtol=0, atol=1e-12)
    assert d["theta_obj_rad"] == pytest.approx(z[2], abs=1e-12)
    ev = np.linalg.eigvalsh(gradient(tb, D, z)[1])
    assert np.all(ev > 0), ev


def test_the_printed_fold_bracket_contains_the_true_fold():
    Dstar = true_fold(3.0)
    r = predict("--angles-deg", "-16.5", "22.5")  # D = 19.5 deg, just beyond
    assert r.returncode == 1 and "fold" in r.stderr and "no stable grasp" in r.stderr
    with pytest.raises(NoEquilibrium) as ei:
        EquilibriumSolver(fast=False).solve(R(-16.5), R(22.5))
    e = ei.value
    assert e.quantity == "fold" and e.value <= Dstar <= e.limit, (e.value, Dstar, e.limit)
    assert e.limit - e.value <= FOLD_TOL_RAD
    lo, hi = e.bracket
    assert 0.5 * (lo[1] - lo[0]) == e.value and 0.5 * (hi[1] - hi[0]) == e.limit
    # the printed bracket (6 decimals of a degree) holds it too
    assert f"D = {math.degrees(e.value):.6f} deg, last minimum" in r.stderr
    assert (
        float(f"{math.degrees(e.value):.6f}") - 1e-6
        <= math.degrees(Dstar)
        <= float(f"{math.degrees(e.limit):.6f}") + 1e-6
    )
    d = json.loads(predict("--angles-deg", "-16.5", "22.5", "--json").stdout)
    assert d["quantity"] == "fold"
    np.testing.assert_allclose(d["fold_bracket_deg"], np.degrees(e.bracket), rtol=0, atol=1e-9)


def _d_of(t1, t2):
    return 0.5 * (t2 - t1)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    theta_bar=st.sampled_from([3.0, 5.0]),
    sign=st.sampled_from([1.0, -1.0]),
    offsets=st.lists(
        st.one_of(
            st.floats(-2.0, 0.5),
            st.floats(-7.0, -0.5).map(lambda u: 10.0**u),
            st.floats(-7.0, -0.5).map(lambda u: -(10.0**u)),
        ),
        min_size=2,
        max_size=6,
    ),
)
@example(theta_bar=3.0, sign=1.0, offsets=[-1.0, -0.03, -0.05, 0.003, -1e-4])
@example(theta_bar=5.0, sign=-1.0, offsets=[-0.5, 1e-3, -1e-5, -0.2])
@example(theta_bar=3.0, sign=1.0, offsets=[-0.5, -0.03125])  # the saddle Newton found first
@example(theta_bar=5.0, sign=1.0, offsets=[0.0, -1e-7])  # a rejection from far away
def test_a_walk_towards_the_fold_says_no_grasp_only_beyond_the_bisected_fold(
    theta_bar, sign, offsets
):
    """A warm-started solver (the predictor's path) walks along θ̄ = const to targets at
    D* + offset (offsets in degrees, some within 1e-7° of the fold). Every grasp lies before
    the true fold and is stable; every "no grasp" lies beyond the bisected fold, whose bracket
    contains the true fold D*."""
    Dstar = true_fold(theta_bar)
    tb = R(theta_bar)
    solver = EquilibriumSolver()
    for off in offsets:
        D = sign * (Dstar + R(off))
        t1, t2 = tb - D, tb + D
        try:
            res = solver.solve(t1, t2)
        except NoEquilibrium as e:
            assert e.quantity == "fold", str(e)
            lo, hi = sorted((abs(e.value), abs(e.limit)))
            assert lo - DSTAR_ACCURACY <= Dstar <= hi + DSTAR_ACCURACY, (lo, Dstar, hi)
            assert hi - lo <= FOLD_TOL_RAD
            assert abs(D) >= lo, (abs(D), lo)  # beyond the bisected fold
            continue
        if res.is_grasp:
            assert abs(D) <= Dstar + DSTAR_ACCURACY, (math.degrees(abs(D)), math.degrees(Dstar))
            assert res.residual < RESIDUAL_TOL and np.all(res.hessian_eigenvalues > 0)
        else:  # a saddle, flagged: only where the continuation found no minimum
            assert abs(D) >= Dstar - FOLD_TOL_RAD, (math.degrees(abs(D)), res.stability)


# ---------------------------------------------------------------- no contact
NARROW = GripperParams(W_obj=0.040)


def independent_contact_angle(p):
    """Mean angle at which the symmetric fingertips touch the upright centred object: the root
    of the (M3) constraint value with zero deformation (= the gap), bracketed."""

    def gap(t):
        C = constraints(p, [0.0, p.L, 0.0, t, t, 0, 0, 0, 0], [0.0] * 9)[0]
        return C[0]

    assert gap(0.0) > 0 > gap(R(20))
    return scipy_optimize.brentq(gap, 0.0, R(20), xtol=1e-15), gap


@pytest.mark.parametrize("fast", [False, True])
def test_fingertips_that_do_not_reach_the_object_are_refused_as_no_contact(fast):
    """Issue 17: this read "Newton did not converge at the symmetric grasp (residual 2.9)"."""
    if fast:
        require("numba")
    onset, gap = independent_contact_angle(NARROW)
    assert 3.0 < math.degrees(onset) < 3.8  # a narrower object: contact later
    with pytest.raises(NoEquilibrium) as ei:
        EquilibriumSolver(NARROW, fast=fast).solve(R(2.0), R(2.0))
    e = ei.value
    assert e.quantity == "no_contact", str(e)
    assert e.limit == pytest.approx(onset, abs=1e-12)
    assert e.gap == pytest.approx((gap(R(2.0)), gap(R(2.0))), abs=1e-15)
    assert e.gap[0] > 1e-3
    msg = str(e)
    assert "no contact at these angles" in msg and "Newton" not in msg
    assert f"gap {e.gap[0]:.4e} m right" in msg
    assert f"mean angle {math.degrees(onset):.4f} deg" in msg
    # just past the onset the same solver grasps (the squeeze is light but holds? at least
    # it is not refused as no contact)
    try:
        EquilibriumSolver(NARROW, fast=fast).solve(onset + R(0.05), onset + R(0.05))
    except NoEquilibrium as e2:
        assert e2.quantity != "no_contact", str(e2)


def test_no_contact_with_unequal_angles_names_the_onset_at_the_same_half_difference():
    onset0, _ = independent_contact_angle(NARROW)
    with pytest.raises(NoEquilibrium) as ei:
        EquilibriumSolver(NARROW, fast=False).solve(R(0.0), R(3.0))
    e = ei.value
    assert e.quantity == "no_contact"
    D = R(1.5)
    # independently: at the onset the play (sum of the two (M3) values at zero
    # deformation, object upright) vanishes
    t = e.limit
    C = constraints(NARROW, [0.0, NARROW.L, 0.0, t - D, t + D, 0, 0, 0, 0], [0.0] * 9)[0]
    assert C[0] + C[1] == pytest.approx(0.0, abs=1e-15)
    assert t > onset0  # asymmetry widens the play
    assert f"({math.degrees(t - D):.4f}, {math.degrees(t + D):.4f}) deg" in str(e)


def test_predict_cli_says_no_contact():
    r = predict("--angles-deg", "-3", "-3", "--json")
    assert r.returncode == 1
    d = json.loads(r.stdout)
    assert d["quantity"] == "no_contact" and "no contact at these angles" in d["error"]
    # Table I: the caps touch the faces at 0 deg (Fig. 9(a), y = L); the gap at -3 deg from
    # (M3) at zero deformation
    C = constraints(P, [0.0, P.L, 0.0, R(-3), R(-3), 0, 0, 0, 0], [0.0] * 9)[0]
    assert d["gap_m"] == pytest.approx([C[0], C[1]], abs=1e-15)
    assert d["contact_begins_deg"] == pytest.approx([0.0, 0.0], abs=1e-9)


def test_the_onset_for_equal_angles_is_the_undeformed_contact_angle():
    from soft_gripper.core.equilibrium import contact_onset_mean_angle
    from soft_gripper.core.scene import undeformed_contact

    for p in (P, NARROW):
        assert contact_onset_mean_angle(p, 0.0) == pytest.approx(
            undeformed_contact(p)[0], abs=1e-15
        )
    # no onset where cos D makes the fingertips unable to reach an upright object
    assert contact_onset_mean_angle(NARROW, R(89.9)) is None


@pytest.mark.parametrize("fast", [False, True])
def test_the_warm_path_continues_from_the_last_grasp_where_newton_finds_the_saddle(fast):
    """The predictor's path (one warm-started solver): from the grasp 0.5 deg below the fold,
    Newton at 0.03125 deg below it lands on the saddle; the branch is continued from the last
    grasp (fewer iterations than from the symmetric grasp) to the minimum a cold solve finds."""
    if fast:
        require("numba")
    Dstar, tb = true_fold(3.0), R(3.0)
    warm = EquilibriumSolver(fast=fast)
    warm.solve(tb - Dstar + R(0.5), tb + Dstar - R(0.5))
    D = Dstar - R(0.03125)
    # Newton alone from the last answer ends on the saddle (what the old code returned)
    z, ok, _, _, st_ = warm._newton(tb - D, tb + D, warm._last)
    assert ok and warm._classify(st_)[0] == "saddle"
    a = warm.solve(tb - D, tb + D)
    b = EquilibriumSolver(fast=fast).solve(tb - D, tb + D)
    assert a.is_grasp and b.is_grasp and a.method == b.method == "continuation"
    assert a.iterations < b.iterations
    np.testing.assert_allclose(a.pose, b.pose, rtol=0, atol=1e-12)


def test_no_contact_is_refused_before_any_newton_solve(monkeypatch):
    """The early exit: with the symmetric grasp's gap (closed form, equal to contact_gaps')
    open, solve() refuses at once, from any warm start (a grasp map's cheapest half)."""
    from soft_gripper.core.equilibrium import contact_gaps, symmetric_gap

    for deg in (-20.0, 0.0, 2.0, 3.5, 10.0):
        tb = R(deg)
        assert symmetric_gap(NARROW, tb) == pytest.approx(
            contact_gaps(NARROW, tb, tb)[0], abs=1e-16
        )
    solver = EquilibriumSolver(NARROW)
    solver.solve(R(8.0), R(8.0))  # a warm start and a last grasp to continue from

    def newton(*a, **k):
        raise AssertionError("Newton ran where the gap says no contact")

    monkeypatch.setattr(solver.strategy, "newton", newton)
    with pytest.raises(NoEquilibrium) as ei:
        solver.solve(R(-1.0), R(5.0))  # mean angle 2 deg: open, with a half-difference
    assert ei.value.quantity == "no_contact"


def test_from_last_grasp_false_continues_from_the_symmetric_grasp_only(monkeypatch):
    """A sweep's solver (from_last_grasp=False) never starts the continuation at the grasp
    of the point before: beyond the fold it reaches the same verdict as a fresh solver."""
    origins = []
    solvers = {f: EquilibriumSolver(from_last_grasp=f) for f in (True, False)}
    for flag, s in solvers.items():
        follow = s._follow

        def spy(start, z, ex, lam, target, origin, follow=follow, flag=flag):
            origins.append((flag, origin))
            return follow(start, z, ex, lam, target, origin)

        monkeypatch.setattr(s, "_follow", spy)
        s.solve(R(-10.0), R(20.0))  # a grasp (Table II motion 4)
        with pytest.raises(NoEquilibrium) as ei:
            s.solve(R(-15.0), R(25.0))  # beyond the fold (motion 7)
        assert ei.value.quantity == "fold"
    assert (True, "the last grasp") in origins
    assert [o for f, o in origins if not f and o == "the last grasp"] == []
    with pytest.raises(NoEquilibrium) as fresh:
        EquilibriumSolver().solve(R(-15.0), R(25.0))
    assert str(ei.value) == str(fresh.value)


def test_a_repeated_target_reuses_the_continuation_without_the_last_grasp(monkeypatch):
    """from_last_grasp=False: the continuation depends on the target alone, so solving the
    same non-grasp again (a sweep does, from the initial pose) runs it once, same answer."""
    s = EquilibriumSolver(from_last_grasp=False)
    calls = []
    cont = s._continuation
    monkeypatch.setattr(s, "_continuation", lambda *a: calls.append(a) or cont(*a))

    def verdict():
        try:
            r = s.solve(R(-15.0), R(25.0))  # beyond the fold (Table II motion 7)
            return r.stability, tuple(r.pose)
        except NoEquilibrium as e:
            return str(e)

    first = verdict()
    s.reset()
    assert verdict() == first and len(calls) == 1
    with pytest.raises(NoEquilibrium):
        s.solve(R(-16.0), R(26.0))  # another continuation: the memo holds the last one only
    s.reset()
    assert verdict() == first and len(calls) == 3
