"""What a sweep says about the Table I gripper, checked independently.

* The (theta1, theta2) predictor map: the boundary between "stable" and beyond
  the fold lies where a bisection written here (plain Newton on the reference
  residual along lines of constant mean angle, the Hessian's sign) finds the fold;
  swapping the fingers mirrors the map exactly.
* Monte Carlo: far inside the stable region every sample holds; with the
  covariance shrunk to zero every sample is the nominal run.
"""

from __future__ import annotations

import csv
import math
from collections import Counter

import numpy as np
import pytest
from sweep_helpers import KP, SHORT_SCENE, write

from soft_gripper.core.equilibrium import EquilibriumSolver
from soft_gripper.core.simulation import simulate
from soft_gripper.io.scene_files import load_scene
from soft_gripper.sweep import load_spec, run
from soft_gripper.sweep.report import summarise, wilson_interval

NEG, POS = list(range(-19, -12)), list(range(17, 26))
#: (mean angle, deg): lines that cross the fold inside the grid
LINES = (2, 3, 4, 5)


class Quiet:
    def add(self, n, force=False):
        pass


def _rows(out):
    with open(out / "results.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _branch_minimum(solver, tbar, D, z):
    """Plain Newton on the reference residual from ``z``: (z, a valid strict minimum?)."""
    for _ in range(50):
        F, J, ex = solver.residual_and_jacobian(tbar - D, tbar + D, z)
        if not np.all(np.isfinite(F)):
            return z, False
        if np.max(np.abs(F)) < 1e-9:
            ev = np.linalg.eigvalsh(0.5 * (ex["hess"] + ex["hess"].T))
            return z, bool(ev.min() > 0 and min(ex["dn"]) > 0)
        z = z - np.linalg.solve(J, F)
    return z, False


def fold_half_difference(scene, tbar, step=math.radians(0.25), tol=math.radians(1e-4)):
    """D (rad) where the branch of minima from (tbar, tbar) ends: march, then bisect."""
    solver = EquilibriumSolver(
        scene.gripper, scene.effects, scene.kappa(), initial_pose=scene.initial_pose, fast=False
    )
    z, ok = _branch_minimum(solver, tbar, 0.0, np.array(scene.initial_pose, float))
    assert ok, "no grasp at the symmetric start"
    D = 0.0
    while D < math.radians(40):
        zn, ok = _branch_minimum(solver, tbar, D + step, z.copy())
        if not ok:
            lo, hi = D, D + step
            while hi - lo > tol:
                mid = 0.5 * (lo + hi)
                zm, okm = _branch_minimum(solver, tbar, mid, z.copy())
                if okm:
                    lo, z = mid, zm
                else:
                    hi = mid
            return 0.5 * (lo + hi)
        z, D = zn, D + step
    raise AssertionError("no fold within 40 deg")


@pytest.fixture(scope="module")
def grasp_map(tmp_path_factory):
    d = tmp_path_factory.mktemp("map")
    axis = {"values": [float(v) for v in NEG + POS]}
    spec = load_spec(
        write(
            d,
            "map.yaml",
            {
                "scene": "table2",
                "compute": "predict",
                "grid": {"theta1_deg": axis, "theta2_deg": axis},
            },
        )
    )
    run(spec, d / "out", workers=1, progress=Quiet())
    return {(float(r["theta1_deg"]), float(r["theta2_deg"])): r for r in _rows(d / "out")}


@pytest.mark.parametrize("tbar", LINES)
def test_the_stable_boundary_is_the_fold_found_by_bisection(grasp_map, tbar):
    D_star = math.degrees(fold_half_difference(load_scene("table2"), math.radians(tbar)))
    seen = {"inside": 0, "beyond": 0}
    for D in range(0, 30):
        r = grasp_map.get((float(tbar - D), float(tbar + D)))
        if r is None or abs(D - D_star) < 0.02:
            continue
        if D < D_star:
            assert r["class"] == "stable", (tbar, D, D_star, r["class"], r["diagnosis"])
            seen["inside"] += 1
        elif D < D_star + 3:
            assert r["class"] in ("beyond_fold", "saddle"), (tbar, D, D_star, r["class"])
            seen["beyond"] += 1
    assert seen["inside"] >= 1 and seen["beyond"] >= 1, (tbar, D_star, seen)


def _assert_mirror_symmetric(grasp_map):
    """Every point and its mirror: the same class, and the mirrored pose to the bit."""
    for (a, b), r in grasp_map.items():
        m = grasp_map[(b, a)]
        assert r["class"] == m["class"], ((a, b), r["class"], m["class"])
        if r["x_m"]:
            # the mirror: x and the object's angle change sign, y is the same
            assert float(r["x_m"]) == -float(m["x_m"]), (a, b)
            assert float(r["theta_obj_rad"]) == -float(m["theta_obj_rad"]), (a, b)
            assert r["y_m"] == m["y_m"] and r["iterations"] == m["iterations"], (a, b)
    return Counter(r["class"] for r in grasp_map.values())


def test_the_map_is_mirror_symmetric(grasp_map):
    classes = _assert_mirror_symmetric(grasp_map)
    assert classes["stable"] > 10 and len(classes) >= 3, classes


def test_a_fine_map_where_two_branches_coexist_is_mirror_symmetric(tmp_path):
    """The 200 x 200 Table I map's axis values around the fold at large half-difference
    and where a stable grasp off the branch from the symmetric grasp coexists with the
    cap edge: a row's warm start once found, there, a saddle or a minimum its mirrored
    column did not (8 pairs of the 200 x 200 map differed)."""
    grid = np.linspace(-30.0, 30.0, 200)
    keep = ((-24.5 <= grid) & (grid <= -17.0)) | ((-8.0 <= grid) & (grid <= -7.4))
    keep |= (19.0 <= grid) & (grid <= 25.6)
    axis = {"values": [float(v) for v in grid[keep]]}
    spec = load_spec(
        write(
            tmp_path,
            "fine.yaml",
            {
                "scene": "table2",
                "compute": "predict",
                "grid": {"theta1_deg": axis, "theta2_deg": axis},
            },
        )
    )
    run(spec, tmp_path / "out", workers=1, progress=Quiet())
    rows = {(float(r["theta1_deg"]), float(r["theta2_deg"])): r for r in _rows(tmp_path / "out")}
    classes = _assert_mirror_symmetric(rows)
    assert {"stable", "saddle", "beyond_fold", "cap_edge"} <= set(classes), classes


def _ident(d, scale_E=0.03, scale_kp=0.05):
    names = ["gripper.E", KP]
    mean = [2.32e5, getattr(load_scene("table2").pid, KP.split(".")[1])]
    sd = [scale_E * mean[0], scale_kp * mean[1]]
    cov = [[sd[0] ** 2, 0.3 * sd[0] * sd[1]], [0.3 * sd[0] * sd[1], sd[1] ** 2]]
    return write(
        d,
        "ident.json",
        {
            "parameters": [
                {
                    "name": n,
                    "value": v,
                    "stderr": s,
                    "ci95": [v - 2 * s, v + 2 * s],
                    "unit": u,
                    "identifiable": True,
                }
                for n, v, s, u in zip(names, mean, sd, ["Pa", "N*m/rad"])
            ],
            "covariance": {"names": names, "matrix": cov},
        },
    )


def _monte_carlo_spec(d, n, **normal):
    """A Monte Carlo spec over short.yaml (written by the caller) from _ident's estimate."""
    _ident(d)
    samples = {"n": n, "seed": 11, "normal": {"from": "ident.json", **normal}}
    return load_spec(
        write(d, "mc.yaml", {"scene": "short.yaml", "compute": "simulate", "samples": samples})
    )


def test_far_inside_the_stable_region_every_sample_holds(tmp_path):
    write(tmp_path, "short.yaml", SHORT_SCENE)
    spec = _monte_carlo_spec(tmp_path, 8)
    assert np.std(spec.points[:, 0]) > 1e3  # the samples do differ
    run(spec, tmp_path / "out", workers=1, progress=Quiet())
    s = summarise(spec, _rows(tmp_path / "out"))
    for m in s["motions"]:
        assert m["held"] == 8 and m["hold_probability"] == 1.0
        assert m["wilson95"] == list(wilson_interval(8, 8))


def test_covariance_shrunk_to_zero_gives_the_nominal_run_for_every_sample(tmp_path):
    short = write(tmp_path, "short.yaml", SHORT_SCENE)
    spec = _monte_carlo_spec(tmp_path, 3, scale=0.0)
    run(spec, tmp_path / "out", workers=1, progress=Quiet())
    rows = _rows(tmp_path / "out")
    nominal = simulate(load_scene(short))  # the scene itself, no sweep involved
    for r in rows:
        assert r["status"] == "completed"
        for m in nominal.motions:
            p = f"m{m.index}_"
            assert float(r[p + "x_m"]) == float(m.pose[0])
            assert float(r[p + "y_m"]) == float(m.pose[1])
            assert float(r[p + "theta_obj_rad"]) == float(m.pose[2])
            assert float(r[p + "theta1_deg"]) == math.degrees(m.theta[0])
            assert float(r[p + "max_friction_ratio"]) == float(m.max_friction_ratio)
