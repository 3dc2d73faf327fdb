"""Swapping the fingers mirrors the static grasp to the bit (docs/model.md §8).

For a gripper whose two fingers are alike, the pose at (θ2, θ1) is the mirror of the
pose at (θ1, θ2): x → −x, θ → −θ, y unchanged (and, without d_t, the two rolling
multipliers swap).  The residual, its Jacobian, Newton's iterates and the path-free
solve (:meth:`EquilibriumSolver.solve_own`) must honour that exactly, not to a
tolerance: far from a root, 60 damped Newton iterations amplify a last-bit difference
into a saddle found on one side of a grasp map and not on the other.
"""

import dataclasses
import math

import numpy as np
import pytest
from deps import require

from soft_gripper.core.equilibrium import EquilibriumSolver, NoEquilibrium
from soft_gripper.core.params import Effects
from soft_gripper.io.scene_files import load_scene

require("numba")  # the compiled strategy is one of the two checked

EFFECTS = {
    "parallel": Effects(),
    "no_dt": dataclasses.replace(Effects(), tangential_deformation=False),
    "radial": dataclasses.replace(Effects(), fingertip_model="radial"),
}
#: Table I points (deg) where Newton from the initial pose wanders for 30-60 iterations
#: (a 200 x 200 map found a saddle at one of each pair and not at its mirror before the
#: Hessian's two tips were summed apart)
WANDERING = [(-19.748743718592966, 23.36683417085427), (-18.542713567839197, 24.271356783919593)]


def _mirror(n):
    """The signed permutation P of z (and of F): z(θ2, θ1) = P z(θ1, θ2)."""
    P = np.diag([-1.0, 1.0, -1.0, 1.0, 1.0][:n])
    if n == 5:
        P[3:, 3:] = [[0.0, 1.0], [1.0, 0.0]]  # the rolling multipliers swap
    return P


def _solver(effects, fast):
    scene = load_scene("table2")
    return EquilibriumSolver(
        scene.gripper,
        effects,
        scene.kappa(),
        initial_pose=scene.initial_pose,
        fast=fast,
        from_last_grasp=False,
    )


def _compiled_eval(s, th1, th2, z):
    fe = s.strategy.fe
    n = z.size
    F, J = np.empty(n), np.empty((n, n))
    fe.eq_eval(th1, th2, z, s._Q, F, J, np.empty(fe.NEX))
    return F, J


@pytest.mark.parametrize("name", sorted(EFFECTS))
@pytest.mark.parametrize("fast", [True, False], ids=["compiled", "reference"])
def test_the_residual_and_jacobian_of_the_mirror_are_the_mirror_bit_for_bit(name, fast):
    s = _solver(EFFECTS[name], fast)
    n = 3 if s._has_dt else 5
    P = _mirror(n)
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(60):
        z = np.array([0.0, 0.07, 0.0, 2.0, -1.0][:n]) + np.array(
            [0.02, 0.008, 0.4, 3.0, 3.0][:n]
        ) * rng.uniform(-1, 1, n)
        th1, th2 = rng.uniform(-0.45, 0.45, 2)
        if fast:
            F, J = _compiled_eval(s, th1, th2, z)
            Fm, Jm = _compiled_eval(s, th2, th1, P @ z)
        else:
            F, J, _ = s.residual_and_jacobian(th1, th2, z)
            Fm, Jm, _ = s.residual_and_jacobian(th2, th1, P @ z)
        if not np.all(np.isfinite(F)):
            continue
        assert (P @ F).tobytes() == Fm.tobytes(), (name, th1, th2, z, P @ F - Fm)
        assert (P @ J @ P.T).tobytes() == Jm.tobytes(), (name, th1, th2, z, P @ J @ P.T - Jm)
        checked += 1
    assert checked >= 40


@pytest.mark.parametrize("point", WANDERING)
def test_newton_from_the_initial_pose_wanders_the_same_way_on_both_sides(point):
    s = _solver(Effects(), True)
    a, b = (math.radians(v) for v in point)
    P = _mirror(3)
    z0 = s._start_vector()
    for k in (1, 5, 10, 11, 20, 30, 40, 60):
        z, ok, it, r, _ = s.strategy.newton(a, b, z0, k)
        zm, okm, itm, rm, _ = s.strategy.newton(b, a, z0, k)
        assert (ok, it, r) == (okm, itm, rm), (point, k)
        assert (P @ z).tobytes() == zm.tobytes(), (point, k, P @ z - zm)


def _own(s, th1, th2):
    try:
        r = s.solve_own(th1, th2)
        return (r.stability, r.method, r.iterations, r.pose.tobytes())
    except NoEquilibrium as e:
        return (e.quantity, e.reason)


def test_solve_own_depends_on_the_angles_alone_and_mirrors_exactly():
    """The same answers, to the bit, whatever was solved before (forwards, backwards, a
    fresh solver each), and the mirrored point's answer is the mirror."""
    grid = [math.radians(v) for v in np.linspace(-24.0, 26.0, 11)]
    pts = [(a, b) for a in grid for b in grid] + [
        tuple(math.radians(v) for v in p) for p in WANDERING
    ]
    s = _solver(Effects(), True)
    forwards = {p: _own(s, *p) for p in pts}
    backwards = {p: _own(s, *p) for p in reversed(pts)}
    fresh = {p: _own(_solver(Effects(), True), *p) for p in pts[::7]}
    assert backwards == forwards
    assert all(fresh[p] == forwards[p] for p in fresh)
    kinds = set()
    for (a, b), ans in forwards.items():
        m = forwards.get((b, a)) or _own(s, b, a)
        if len(ans) == 2:  # a refusal: the same quantity (the message names the side)
            assert m[0] == ans[0], ((a, b), ans, m)
        else:
            assert m[:3] == ans[:3], ((a, b), ans, m)
            pose = np.frombuffer(ans[3])
            assert np.frombuffer(m[3]).tobytes() == (_mirror(3) @ pose).tobytes()
        kinds.add(ans[0])
    assert {"minimum", "saddle", "fold"} <= kinds, kinds
