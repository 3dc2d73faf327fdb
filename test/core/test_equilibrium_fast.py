"""The compiled equilibrium Newton agrees with the reference (docs/model.md §8)."""

import dataclasses
import math

import numpy as np
import pytest
from deps import require

from soft_gripper.core.equilibrium import EquilibriumSolver, NoEquilibrium
from soft_gripper.core.fast import HAVE_NUMBA
from soft_gripper.core.params import Effects, GripperParams

require("numba")  # the compiled Newton is what this module tests

EFFECTS = {
    "parallel": Effects(),
    "no_dt": dataclasses.replace(Effects(), tangential_deformation=False),
    "radial": dataclasses.replace(Effects(), fingertip_model="radial"),
    "no_gravity": dataclasses.replace(Effects(), gravity=False),
}


def _solve(solver, th1, th2):
    try:
        return solver.solve(th1, th2), None
    except NoEquilibrium as e:
        return None, (e.quantity, e.fingertip, str(e))


@pytest.mark.parametrize("name", sorted(EFFECTS))
def test_fast_and_reference_agree_along_a_sweep_through_the_fold(name):
    eff = EFFECTS[name]
    ref = EquilibriumSolver(GripperParams(), eff, fast=False)
    fast = EquilibriumSolver(GripperParams(), eff, fast=True)
    assert fast.fast and not ref.fast
    kinds = set()
    for D in np.arange(-24.0, 24.1, 4.0):
        th1, th2 = math.radians(4.0 - D), math.radians(4.0 + D)
        ra, ea = _solve(ref, th1, th2)
        rb, eb = _solve(fast, th1, th2)
        assert ea == eb
        if ra is None:
            kinds.add(ea[0])
            continue
        kinds.add(ra.stability)
        # iteration counts may differ: a warm start far from the answer backtracks
        # along a path that rounding (1e-18 in the start) can change
        assert (rb.stability, rb.method, rb.converged) == (ra.stability, ra.method, ra.converged)
        np.testing.assert_allclose(rb.pose, ra.pose, rtol=0, atol=1e-12)
        for f in ("dn", "dt", "theta_p"):
            np.testing.assert_allclose(getattr(rb, f), getattr(ra, f), rtol=0, atol=1e-12)
        for f in ("normal_force", "tangential_force"):
            np.testing.assert_allclose(getattr(rb, f), getattr(ra, f), rtol=1e-9, atol=1e-9)
        ev = ra.hessian_eigenvalues
        assert rb.hessian_eigenvalues.shape == ev.shape
        np.testing.assert_allclose(
            rb.hessian_eigenvalues, ev, rtol=1e-7, atol=1e-9 * np.max(np.abs(ev))
        )
    if name == "parallel":
        assert {"minimum", "fold"} <= kinds


def test_fast_residual_matches_the_reference_residual_and_jacobian():
    from soft_gripper.core.generated import fast_equilibrium as fe

    for eff in EFFECTS.values():
        s = EquilibriumSolver(GripperParams(), eff, fast=True)
        n = 3 if s._has_dt else 5
        rng = np.random.default_rng(1)
        for _ in range(5):
            z = np.array([1e-3, s.params.L, 0.05, 3.0, -2.0][:n]) + 1e-4 * rng.standard_normal(n)
            th1, th2 = math.radians(3.0), math.radians(7.0)
            F, J, _ = s.residual_and_jacobian(th1, th2, z)
            Fb, Jb, ex = np.empty(n), np.empty((n, n)), np.empty(fe.NEX)
            r = fe.eq_eval(th1, th2, z, s._Q, Fb, Jb, ex)
            np.testing.assert_allclose(Fb, F, rtol=1e-12, atol=1e-12 * np.max(np.abs(F)))
            np.testing.assert_allclose(Jb, J, rtol=1e-12, atol=1e-12 * np.max(np.abs(J)))
            assert r == pytest.approx(np.max(np.abs(F)), rel=1e-12)


def test_the_backtracking_trial_points_residual_is_the_full_evaluations_bit_for_bit():
    """The Newton's backtracking evaluates its trial points without the Jacobian
    (``_eval_into(..., full=False)``): its residual and max-norm must be the full
    evaluation's to the bit (the accepted iterate, and every later iterate, depend on
    which trial passes), for each variant (with d_t, the KKT system without, radial)."""
    from soft_gripper.core.generated import fast_equilibrium as fe

    for name, eff in EFFECTS.items():
        s = EquilibriumSolver(GripperParams(), eff, fast=True)
        n = 3 if s._has_dt else 5
        rng = np.random.default_rng(2)
        for _ in range(20):
            z = np.array([1e-3, s.params.L, 0.05, 3.0, -2.0][:n]) + 1e-3 * rng.standard_normal(n)
            th1, th2 = rng.uniform(-0.4, 0.4, 2)
            F, J, ex = np.full(n, np.nan), np.empty((n, n)), np.empty(fe.NEX)
            r = fe.eq_eval(th1, th2, z, s._Q, F, J, ex)
            Ft = np.full(n, np.nan)
            ws = (np.empty((4, 3)), np.empty(3), np.empty((2, 3, 3)))
            rt = fe._eval_into(
                th1, th2, z, s._Q, Ft, np.empty((n, n)), np.empty(fe.NEX), *ws, False
            )
            assert Ft.tobytes() == F.tobytes(), (name, z, Ft - F)
            assert rt == r, name


def test_default_is_the_compiled_path():
    assert EquilibriumSolver().fast is HAVE_NUMBA


def test_compiled_continuation_agrees_with_the_reference_over_a_grasp_map():
    """The continuation (``_follow``) runs compiled in the fast strategy (``eq_follow``) and in
    Python in the reference: on a coarse Table I map, walked warm along its rows as a sweep
    does, every class, message (fold brackets to 1e-6 deg) and pose agree."""
    from soft_gripper.io.scene_files import load_scene

    sc = load_scene("table2")
    solvers = [
        EquilibriumSolver(sc.gripper, sc.effects, sc.kappa(), sc.initial_pose, fast=f)
        for f in (False, True)
    ]
    axis = np.radians(np.arange(-28.0, 29.0, 8.0))
    kinds = set()
    for th1 in axis:
        for s in solvers:
            s.reset()
        for th2 in axis:
            (ra, ea), (rb, eb) = (_solve(s, th1, th2) for s in solvers)
            assert ea == eb, (math.degrees(th1), math.degrees(th2))
            if ra is None:
                kinds.add(ea[0])
                continue
            kinds.add((ra.stability, ra.method))
            assert (rb.stability, rb.method) == (ra.stability, ra.method)
            np.testing.assert_allclose(rb.pose, ra.pose, rtol=0, atol=1e-12)
    # the map's continuation paths: ending in the fold, leaving validity, reaching a minimum
    assert {"fold", "cap_edge_angle", "dn", ("minimum", "continuation")} <= kinds, kinds


def _outcome(solver, th1, th2):
    """(class or quantity, message, pose) of one solve: what a sweep's row is made of."""
    try:
        r = solver.solve(th1, th2)
    except NoEquilibrium as e:
        return (e.quantity, str(e), e.value, e.limit, e.bracket)
    return (r.stability, r.method, r.iterations, tuple(r.pose), tuple(r.dn))


def test_the_remembered_symmetric_grasp_changes_no_answer_and_depends_on_no_order():
    """A solver remembers the symmetric grasp of each mean angle it continued from
    (``_symmetric_grasp``): points sharing a mean angle, solved one after the other by one
    solver in either order, give what a fresh solver gives each of them alone: the same
    classes, messages (the target's own angles in them), fold brackets and poses. The mean
    angles include the Table I map's classes that come from the symmetric grasp itself (no
    squeeze, Newton failing there) and from its branch (cap edge, fold, a saddle)."""
    from soft_gripper.io.scene_files import load_scene

    sc = load_scene("table2")

    def solver():
        return EquilibriumSolver(
            sc.gripper, sc.effects, sc.kappa(), sc.initial_pose, from_last_grasp=False
        )

    targets = [
        (tbar - D, tbar + D)
        for tbar in np.radians([0.0, 0.1, 5.0, 12.06, 20.0])
        for D in np.radians([-24.0, -17.0, -9.0, 9.0, 17.0, 24.0])
    ]
    alone = [_outcome(solver(), *t) for t in targets]
    kinds = {o[0] for o in alone}
    assert {"stability", "fold", "cap_edge_angle"} <= kinds, kinds
    for order in (targets, targets[::-1]):
        s = solver()
        seen = {}
        for t in order:
            s.reset()  # the warm start forgotten, the remembered grasps kept
            seen[t] = _outcome(s, *t)
        for t, a in zip(targets, alone):
            assert seen[t] == a, (np.degrees(t), seen[t], a)
            s.reset()
            assert _outcome(s, *t) == a  # again, every grasp remembered
    # shared: 30 targets, 5 mean angles (a few more where θ̄ ± D rounds apart again)
    assert len(s._symmetric) <= 10
