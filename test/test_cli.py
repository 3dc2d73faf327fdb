"""The ``soft-gripper`` console script, run as a user would (a subprocess)."""

import json
import math
import pathlib
import subprocess
import sys

import pytest
import yaml

EXE = str(pathlib.Path(sys.executable).parent / "soft-gripper")


def run(*args, timeout=300):
    return subprocess.run([EXE, *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture
def short_scene(tmp_path):
    p = tmp_path / "short.yaml"
    p.write_text(
        yaml.safe_dump(
            {"name": "short", "schedule": {"hold_s": 0.5, "motions_deg": [[6, 6], [8, 4]]}}
        )
    )
    return p


def test_simulate_json_schema_and_csv(short_scene, tmp_path):
    out = tmp_path / "run.csv"
    r = run(
        "simulate",
        str(short_scene),
        "--json",
        "--out",
        str(out),
        "--integrator",
        "radau",
        "--rtol",
        "1e-6",
    )
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["scene"] == "short" and d["integrator"] == "radau"
    assert d["sim_time_s"] == pytest.approx(1.0) and d["wall_time_s"] > 0
    assert [m["index"] for m in d["motions"]] == [1, 2]
    for m in d["motions"]:
        for k in (
            "desired_deg",
            "theta_deg",
            "x_m",
            "y_m",
            "theta_obj_rad",
            "max_constraint_residual",
        ):
            assert k in m
        assert len(m["desired_deg"]) == len(m["theta_deg"]) == 2
    assert d["motions"][1]["desired_deg"] == pytest.approx([8, 4])
    # the CSV's last row is the last motion's end
    from soft_gripper.io.results import read_csv

    names, data = read_csv(out)
    assert names[0] == "t" and data.shape[0] == 1001  # 1 kHz over 1 s, both ends
    assert data[-1, names.index("x")] == pytest.approx(d["motions"][1]["x_m"], abs=1e-15)


def test_simulate_prints_a_table_per_motion(short_scene):
    r = run("simulate", str(short_scene), "--integrator", "rosenbrock_w2", "--step", "1e-3")
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stdout.splitlines() if ln.strip()[:1].isdigit()]
    assert len(lines) == 2 and "theta (deg)" in r.stdout


def test_the_old_integrator_name_is_refused_with_the_new_one(short_scene, tmp_path):
    """``ros2`` was renamed ``rosenbrock_w2``: the CLI and a scene file say so (exit 2)."""
    r = run("simulate", str(short_scene), "--integrator", "ros2")
    assert r.returncode == 2
    assert "'ros2' was renamed 'rosenbrock_w2'" in r.stderr
    p = tmp_path / "old.yaml"
    p.write_text(
        yaml.safe_dump(
            {
                "name": "old",
                "integrator": {"name": "ros2"},
                "schedule": {"hold_s": 0.1, "motions_deg": [[6, 6]]},
            }
        )
    )
    r = run("simulate", str(p))
    assert r.returncode == 2
    assert "integrator.name" in r.stderr and "rosenbrock_w2" in r.stderr, r.stderr


def test_predict_json_schema():
    r = run("predict", "--angles-deg", "-2", "13", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    for k in ("x_m", "y_m", "theta_obj_rad", "dn_m", "dt_m", "converged", "iterations"):
        assert k in d
    assert d["converged"] and d["is_grasp"] and len(d["dn_m"]) == 2
    # Regression value: 10.744 deg is what `soft-gripper predict --angles-deg -2 13 --json`
    # printed at commit 3bf8e15 (the predictor itself; the Table II run settles on the same
    # pose, test_table2.py).  Independently of that number: the mirror image (swap the
    # fingers' angles) mirrors x and theta_obj and keeps y (the gripper is symmetric).
    assert math.degrees(d["theta_obj_rad"]) == pytest.approx(10.744, abs=0.01)
    m = json.loads(run("predict", "--angles-deg", "13", "-2", "--json").stdout)
    assert m["theta_obj_rad"] == pytest.approx(-d["theta_obj_rad"], abs=1e-9)
    assert m["x_m"] == pytest.approx(-d["x_m"], abs=1e-12)
    assert m["y_m"] == pytest.approx(d["y_m"], abs=1e-12)


def test_predict_beyond_the_fold_says_so():
    r = run("predict", "--angles-deg", "-15", "25")
    assert r.returncode == 1
    assert "fold" in r.stderr and "no stable grasp" in r.stderr


def test_bad_scene_exit_2_with_file_key_value(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("gripper:\n  E: -1.0\n")
    r = run("simulate", str(p))
    assert r.returncode == 2
    assert str(p) in r.stderr and "gripper.E" in r.stderr and "-1.0" in r.stderr
    assert r.stdout == ""


def test_angles_outside_joint_limits_refused():
    r = run("predict", "--angles-deg", "45", "0")
    assert r.returncode == 2 and "joint limits" in r.stderr


def test_leaving_validity_prints_the_diagnosis_not_numbers(tmp_path):
    p = tmp_path / "open.yaml"
    p.write_text(yaml.safe_dump({"schedule": {"hold_s": 1.0, "motions_deg": [[6, 6], [-9, -9]]}}))
    r = run("simulate", str(p), "--integrator", "radau")
    assert r.returncode == 1
    assert "contact lost" in r.stderr and "t = 1." in r.stderr
    assert "motion" not in r.stdout  # no table printed as if all were well


def test_fingertip_press_scene():
    r = run("simulate", "fingertip_press")
    assert r.returncode == 0 and "par d=2mm" in r.stdout


def test_plot_without_matplotlib_says_install_the_plot_extra(monkeypatch, capsys, tmp_path):
    from soft_gripper import cli

    monkeypatch.setitem(sys.modules, "matplotlib", None)  # as if not installed
    rc = cli.main(["plot", "--model", "fingertip", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 2
    assert "install the `plot` extra" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_help_is_plain_text(capsys):
    """``soft-gripper --help`` and every subcommand's print no reST markup (````x````)."""
    from soft_gripper.cli import build_parser, main

    commands = build_parser()._subparsers._group_actions[0].choices
    for argv in [["--help"]] + [[c, "--help"] for c in commands]:
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 0
        out = capsys.readouterr().out
        assert "``" not in out and ":class:" not in out, (argv, out)
