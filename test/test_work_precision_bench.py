"""The work–precision bench's data extraction on a tiny run (no timings asserted).

Errors are recomputed here from the two ``simulate`` results by column name,
independently of the bench's slicing; the CSV is read back by its header.
"""

import csv
import dataclasses
import math
import os
import statistics

import numpy as np
import pytest
from script_module import load_script

from soft_gripper.core.scene import Motion
from soft_gripper.core.simulation import SAMPLE_COLUMNS, simulate
from soft_gripper.io.scene_files import load_scene

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def wp():
    return load_script("bench/work_precision.py")


@pytest.fixture(scope="module")
def tiny():
    """Table II's physics, two 20 ms motions (a set-point step), 1 kHz samples."""
    sc = load_scene("table2")
    d = math.radians
    return dataclasses.replace(sc, motions=(Motion((d(6), d(6)), 0.02), Motion((d(8), d(4)), 0.02)))


def test_errors_are_against_the_reference_it_computes(wp, tiny):
    ref = wp.run_simulate("tiny", tiny, "rodas4", "rtol", 1e-10, repeats=1)
    run = wp.run_simulate("tiny", tiny, "radau", "rtol", 1e-3, repeats=2)
    assert run.status == "ok" and len(run.walls) == 2
    err = wp.errors(run, ref)
    # independently: the same two runs through simulate, columns by name
    r_ref = simulate(tiny, integrator="rodas4", rtol=1e-10, atol=1e-13)
    r = simulate(tiny, integrator="radau", rtol=1e-3, atol=1e-6, jacobian=True)
    th = SAMPLE_COLUMNS.index("theta")
    xs = [SAMPLE_COLUMNS.index("x"), SAMPLE_COLUMNS.index("y")]
    assert len(r.samples) == len(r_ref.samples) == 41
    assert err["traj_theta_obj"] == pytest.approx(
        np.abs(r.samples[:, th] - r_ref.samples[:, th]).max(), rel=1e-9, abs=1e-18
    )
    assert err["traj_xy"] == pytest.approx(
        np.abs(r.samples[:, xs] - r_ref.samples[:, xs]).max(), rel=1e-9, abs=1e-18
    )
    end = max(abs(a.pose[2] - b.pose[2]) for a, b in zip(r.motions, r_ref.motions))
    assert err["end_theta_obj"] == pytest.approx(end, rel=1e-9, abs=1e-18)
    joints = max(np.abs(a.theta - b.theta).max() for a, b in zip(r.motions, r_ref.motions))
    assert err["end_joints"] == pytest.approx(joints, rel=1e-9, abs=1e-18)
    # a loose tolerance has a visible error; the trajectory maximum bounds the end values
    assert err["traj_theta_obj"] > 0 and err["traj_theta_obj"] >= err["end_theta_obj"]

    # the floor: a measure below the reference's resolution is raised to it and named
    floor = {k: 0.0 for k in err}
    floor["traj_xy"] = 10 * err["traj_xy"]
    e2, low = wp.floored(err, floor)
    assert low == ["traj_xy"] and e2["traj_xy"] == floor["traj_xy"]
    assert e2["traj_theta_obj"] == err["traj_theta_obj"]


def test_csv_columns_hold_what_they_are_named(wp, tiny, tmp_path):
    ref = wp.run_simulate("tiny", tiny, "rodas4", "rtol", 1e-10, repeats=1)
    run = wp.run_simulate("tiny", tiny, "rodas4", "rtol", 1e-3, repeats=3)
    err, low = wp.floored(wp.errors(run, ref), {k: 0.0 for k in wp.errors(run, ref)})
    path = tmp_path / "wp.csv"
    wp.write_csv(path, [wp.row(run, err, low)])
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == wp.HEAD and len(rows) == 1
    r = rows[0]
    assert r["problem"] == "tiny" and r["method"] == "rodas4" and r["setting"] == "rtol=0.001"
    assert int(r["repeats"]) == 3
    assert float(r["wall_median_s"]) == pytest.approx(statistics.median(run.walls), rel=1e-5)
    assert float(r["wall_min_s"]) == pytest.approx(min(run.walls), rel=1e-5)
    assert float(r["err_traj_theta_obj_rad"]) == pytest.approx(err["traj_theta_obj"], rel=1e-5)
    assert float(r["err_end_theta_obj_rad"]) == pytest.approx(err["end_theta_obj"], rel=1e-5)
    assert float(r["err_traj_xy_m"]) == pytest.approx(err["traj_xy"], rel=1e-5)
    assert int(r["nfev"]) == run.counters[0] and int(r["steps"]) == run.counters[3]
    assert float(r["realtime_factor"]) == pytest.approx(
        0.04 / statistics.median(run.walls), rel=1e-4
    )


def _r(method, wall, err, problem="p", xy=None):
    return dict(
        problem=problem,
        method=method,
        setting="",
        status="ok",
        wall_median_s=wall,
        err_end_theta_obj_rad=err,
        err_traj_theta_obj_rad=err,
        err_traj_xy_m=err if xy is None else xy,
    )


def test_which_integrator_picks_the_cheapest_that_reaches_the_target(wp):
    rows = [
        _r("a", 1.0, 1e-7),
        _r("b", 0.5, 1e-7),
        _r("c", 0.1, 1e-5),
        _r("d", 0.05, 1e-5, xy=1e-2),
        _r("mujoco euler", 2.0, 1e-3, xy=1e-3),
        _r("mujoco rk4", 3.0, 5e-4, xy=5e-4),
    ]
    assert wp.cheapest(rows, "p")["method"] == "b"  # c is cheaper but misses 1e-6
    assert wp.cheapest(rows, "p", target=1e-8) is None
    ((pb, best, vs),) = wp.which_integrator(rows)
    assert pb == "p" and best["method"] == "b"
    # the peer's most accurate is rk4 (5e-4 in x, y); d is cheaper but worse in x, y:
    # c (0.1 s) is our cheapest at least as accurate in every measure: 3.0 / 0.1 = 30x
    peer, match, ratio = vs
    assert peer["method"] == "mujoco rk4" and match["method"] == "c"
    assert ratio == pytest.approx(30.0)
