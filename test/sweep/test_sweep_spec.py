"""Sweep specs: refused before any work (exit 2 naming key and value); points and samples."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sweep_helpers import KD, KP, cli, write

from soft_gripper.cli import main
from soft_gripper.core.equilibrium import NoEquilibrium
from soft_gripper.sweep import SpecError, load_spec
from soft_gripper.sweep.evaluate import classify_failure, rows_text, run_batch
from soft_gripper.sweep.report import wilson_interval

GRID = {"theta1_deg": {"values": [6.0]}, "theta2_deg": {"values": [6.0]}}


@pytest.mark.parametrize(
    "grid, key, value",
    [
        ({"gripper.Q": {"values": [1.0]}}, "gripper.Q", "1.0"),  # unknown key
        ({"gripper.E": {"values": [2.3e5, -1.0]}}, "gripper.E", "-1.0"),  # out of bounds
        ({KP: {"start": 1.0, "stop": 2.0, "num": 0}}, f"grid.{KP}.num", "0"),  # empty axis
        ({"gripper.E": {"values": []}}, "grid.gripper.E.values", "[]"),  # empty axis
        ({"theta1_deg": {"values": [31.0]}, "theta2_deg": {"values": [0.0]}}, "theta1_deg", "31.0"),
    ],
)
def test_bad_input_is_exit_2_naming_key_and_value_before_any_work(
    tmp_path, capsys, grid, key, value
):
    spec = write(
        tmp_path, "s.yaml", {"compute": "predict", "predict": {"theta_deg": [6, 6]}, "grid": grid}
    )
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert key in err and value in err, err
    assert not (tmp_path / "out" / "results.csv").exists()


@pytest.mark.parametrize(
    "extra, key, value",
    [
        ({"bogus": 3}, "bogus", "3"),  # a top-level key
        (
            {"samples": {"n": 2, "uniform": {"gripper.E": [2e5, 3e5]}, "seeds": 1}},
            "samples.seeds",
            "1",
        ),
        (
            {"samples": {"n": 2, "normal": {"from": "r.json", "keys": ["E"], "sigma": 2}}},
            "samples.normal.sigma",
            "2",
        ),
    ],
)
def test_an_unknown_key_is_refused_naming_it_its_value_and_the_known_ones(
    tmp_path, extra, key, value
):
    spec = write(tmp_path, "s.yaml", {"predict": {"theta_deg": [6, 6]}, **extra})
    with pytest.raises(SpecError) as e:
        load_spec(spec)
    assert e.value.key == key and value in str(e.value) and "known:" in str(e.value), e.value


def test_the_console_script_refuses_a_bad_spec_with_exit_2(tmp_path):
    spec = write(
        tmp_path, "s.yaml", {"grid": {"gripper.Q": [1.0]}, "predict": {"theta_deg": [6, 6]}}
    )
    r = cli("sweep", spec, "--out", tmp_path / "out", timeout=120)
    assert r.returncode == 2 and "gripper.Q" in r.stderr, r.stderr


def test_a_scene_that_fails_to_load_is_refused(tmp_path):
    bad = write(tmp_path, "bad_scene.yaml", {"gripper": {"E": -5.0}})
    spec = write(tmp_path, "s.yaml", {"scene": "bad_scene.yaml", "grid": GRID})
    with pytest.raises(SpecError) as e:
        load_spec(spec)
    assert e.value.key == "scene" and "gripper.E" in str(e.value) and "-5.0" in str(e.value)
    assert bad.exists()
    write(tmp_path, "s2.yaml", {"scene": "no_such_scene", "grid": GRID})
    with pytest.raises(SpecError, match="no_such_scene"):
        load_spec(tmp_path / "s2.yaml")


def test_a_sampled_point_outside_the_bounds_is_refused_with_its_value(tmp_path):
    write(
        tmp_path,
        "s.yaml",
        {"grid": GRID, "samples": {"n": 20, "seed": 1, "uniform": {"gripper.c_n": [-50.0, 10.0]}}},
    )
    with pytest.raises(SpecError) as e:
        load_spec(tmp_path / "s.yaml")
    assert e.value.key == "gripper.c_n" and e.value.value < 0


def test_a_point_whose_scene_is_refused_is_a_row_with_its_diagnosis(tmp_path):
    """a < W_obj is a cross-check: each value alone is fine, one combination is not."""
    write(tmp_path, "plain.yaml", {"name": "plain"})  # the undeformed contact of each geometry
    spec = load_spec(
        write(
            tmp_path,
            "s.yaml",
            {
                "scene": "plain.yaml",
                "predict": {"theta_deg": [6, 6]},
                "grid": {
                    "gripper.a": {"values": [0.02, 0.03]},
                    "gripper.W_obj": {"values": [0.049, 0.025]},
                },
            },
        )
    )
    rows = run_batch(spec.payload(), list(range(spec.n_points)), spec.points)
    assert [r["point"] for r in rows] == [0, 1, 2, 3]
    bad = [r for r in rows if r["class"] == "refused"]
    assert len(bad) == 1 and bad[0]["gripper.a"] == 0.03 and bad[0]["gripper.W_obj"] == 0.025
    assert "W_obj" in bad[0]["diagnosis"]


def test_a_rows_text_is_each_cell_written_by_its_type():
    """The table's text, cell by cell as docs/sweeps.md says: a float as its shortest
    round-trip repr (the same float, the same text), bools as true/false, a numpy float
    as the float it is, text quoted where it has a comma or a quote, a missing cell
    empty; read back by csv it gives the cells again."""
    import csv
    import io

    cols = ["point", "x", "ok", "n", "e", "diagnosis", "absent"]
    rows = [
        {
            "point": 3,
            "x": 0.1 + 0.2,
            "ok": True,
            "n": np.int64(7),
            "e": np.float64(1e-300),
            "diagnosis": 'gap 1.2e-3, "far", at (0, 1)',
        },
        {"point": 4, "x": -0.0, "ok": False, "n": 0, "e": math.inf, "diagnosis": ""},
    ]
    text = rows_text(cols, rows)
    assert text.splitlines()[1] == "4,-0.0,false,0,inf,,"
    back = list(csv.reader(io.StringIO(text)))
    assert back[0] == ["3", "0.30000000000000004", "true", "7", "1e-300", rows[0]["diagnosis"], ""]


def test_unknown_failure_quantities_are_their_own_class():
    assert classify_failure(NoEquilibrium(0.1, 0.2, "fold", "x")) == "beyond_fold"
    assert classify_failure(NoEquilibrium(0.1, 0.2, "cap_edge_angle", "x")) == "cap_edge"
    assert classify_failure(NoEquilibrium(0.1, 0.2, "no_contact", "x")) == "no_contact"
    assert classify_failure(NoEquilibrium(0.1, 0.2, "dn", "x", "right", -1e-3, 0.0)) == "no_contact"
    assert (
        classify_failure(NoEquilibrium(0.1, 0.2, "dn", "x", "left", 0.021, 0.02)) == "dn_at_radius"
    )
    assert classify_failure(NoEquilibrium(0.1, 0.2, "something_new", "x")) == "something_new"


def test_grid_order_lhs_strata_and_seeded_samples(tmp_path):
    spec = load_spec(
        write(
            tmp_path,
            "s.yaml",
            {
                "predict": {"theta_deg": [6, 6]},
                "grid": {KP: {"values": [200.0, 300.0]}},
                "samples": {
                    "n": 50,
                    "seed": 4,
                    "method": "lhs",
                    "uniform": {"gripper.E": [2.0e5, 3.0e5], KD: [10.0, 20.0]},
                },
            },
        )
    )
    assert spec.keys == (KP, "gripper.E", KD) and spec.n_points == 100
    assert np.all(spec.points[:50, 0] == 200.0) and np.all(spec.points[50:, 0] == 300.0)
    # the samples repeat for every grid point
    assert np.array_equal(spec.points[:50, 1:], spec.points[50:, 1:])
    for j, (lo, hi) in ((1, (2.0e5, 3.0e5)), (2, (10.0, 20.0))):
        strata = np.floor((spec.points[:50, j] - lo) / (hi - lo) * 50).astype(int)
        assert sorted(strata) == list(range(50))  # one sample per stratum
    again = load_spec(tmp_path / "s.yaml")
    assert np.array_equal(spec.points, again.points) and spec.digest() == again.digest()


def _ident(tmp_path, mean, cov):
    names = ["gripper.E", KP]
    return write(
        tmp_path,
        "ident.json",
        {
            "parameters": [
                {
                    "name": n,
                    "value": v,
                    "stderr": math.sqrt(cov[i][i]),
                    "ci95": [v - 2, v + 2],
                    "unit": "",
                    "identifiable": True,
                }
                for i, (n, v) in enumerate(zip(names, mean))
            ],
            "covariance": {"names": names, "matrix": cov},
        },
    )


def test_normal_samples_follow_the_identification_mean_and_covariance(tmp_path):
    mean = [2.32e5, 300.0]
    cov = [[(5e3) ** 2, 0.6 * 5e3 * 10.0], [0.6 * 5e3 * 10.0, 10.0**2]]
    _ident(tmp_path, mean, cov)
    spec = load_spec(
        write(
            tmp_path,
            "s.yaml",
            {
                "predict": {"theta_deg": [6, 6]},
                "samples": {"n": 1500, "seed": 2, "normal": {"from": "ident.json"}},
            },
        )
    )
    x = spec.points
    se = np.sqrt(np.diag(cov) / 1500)
    assert np.all(np.abs(x.mean(axis=0) - mean) < 4 * se)
    c = np.corrcoef(x.T)[0, 1]
    assert abs(c - 0.6) < 0.06  # ~3.5 standard errors of r at n = 1500
    zero = load_spec(
        write(
            tmp_path,
            "z.yaml",
            {
                "predict": {"theta_deg": [6, 6]},
                "samples": {"n": 5, "seed": 2, "normal": {"from": "ident.json", "scale": 0.0}},
            },
        )
    )
    assert np.all(zero.points == np.array(mean))


def test_wilson_interval_closed_forms():
    z = 1.959963984540054
    assert wilson_interval(10, 10) == (10 / (10 + z * z), 1.0)
    assert wilson_interval(0, 10) == (0.0, z * z / (10 + z * z))
    lo, hi = wilson_interval(5, 10)
    assert lo < 0.5 < hi and math.isclose(0.5 - lo, hi - 0.5)
