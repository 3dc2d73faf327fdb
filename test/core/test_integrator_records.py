"""Integrators are records (issue 19): the consumers ask the record, settings resolve once;
the analytic Jacobian runs by default wherever one exists (issue 17)."""

from __future__ import annotations

import json
import pathlib
import re

import numpy as np
import pytest
import yaml
from scipy.integrate import RK23

from soft_gripper import cli
from soft_gripper.core import fast, integrators
from soft_gripper.core.hardware import SimulatedGripper
from soft_gripper.core.integrators import (
    ATOL_PER_RTOL,
    INTEGRATORS,
    IntegratorRecord,
    make_integrator,
    resolve_settings,
)
from soft_gripper.core.scene import IntegratorSettings, scene_from_dict
from soft_gripper.core.simulation import simulate
from soft_gripper.io.scene_files import load_scene

ROOT = pathlib.Path(__file__).resolve().parents[2]
SHORT = {"name": "short", "schedule": {"hold_s": 0.05, "motions_deg": [[6, 6], [8, 4]]}}


# ----------------------------------------------------------------------------- settings
def test_settings_resolve_scene_then_overrides_then_the_record_defaults():
    scene = IntegratorSettings("radau", rtol=1e-5, atol=None, step_s=None)
    s = resolve_settings(scene=scene)
    assert (s.name, s.rtol, s.atol, s.step_s) == ("radau", 1e-5, ATOL_PER_RTOL * 1e-5, None)
    s = resolve_settings("bdf", rtol=1e-4, scene=scene)
    assert (s.name, s.rtol, s.atol) == ("bdf", 1e-4, pytest.approx(1e-7))
    s = resolve_settings("rk4", scene=scene)
    assert (s.rtol, s.step_s) == (None, INTEGRATORS["rk4"].default_step_s)
    assert resolve_settings().name == integrators.DEFAULT_INTEGRATOR
    assert resolve_settings("radau").rtol == INTEGRATORS["radau"].default_rtol


@pytest.mark.parametrize(
    "kw, key",
    [
        ({"rtol": 0.0}, "rtol"),
        ({"rtol": -1e-6}, "rtol"),
        ({"rtol": float("nan")}, "rtol"),
        ({"atol": 0.0}, "atol"),
    ],
)
def test_a_tolerance_that_is_not_positive_is_refused_in_one_place(kw, key):
    for name in ("radau", "rodas4"):
        with pytest.raises(ValueError, match=rf"{key} = .*must be > 0"):
            resolve_settings(name, **kw)
    with pytest.raises(ValueError, match="step_s = 0"):
        resolve_settings("rk4", step_s=0.0)
    with pytest.raises(ValueError, match="scalar atol"):
        resolve_settings("rodas4", atol=[1e-9] * 3)


def test_an_unknown_or_renamed_integrator_names_where_it_came_from():
    with pytest.raises(ValueError, match=r"--integrator 'nope' is unknown \(known: rk4"):
        resolve_settings("nope", where="--integrator")
    with pytest.raises(ValueError, match="'ros2' was renamed 'rosenbrock_w2'"):
        resolve_settings("ros2")


def test_the_jacobian_is_analytic_by_default_where_the_method_takes_one():
    for name, rec in INTEGRATORS.items():
        s = resolve_settings(name)
        assert s.jacobian == ("analytic" if rec.takes_jacobian else "none"), name
        fd = resolve_settings(name, jacobian="finite-difference")
        assert fd.jacobian == (
            "none"
            if not rec.takes_jacobian
            else "analytic"
            if rec.compiled
            else "finite-difference"
        ), name
    with pytest.raises(ValueError, match="jacobian = 'exact'"):
        resolve_settings("radau", jacobian="exact")


# ----------------------------------------------------------------------------- records
def test_every_odesolver_record_builds_its_class_with_its_settings():
    # a stiff linear test problem, so that LSODA switches to its BDF (Jacobian) mode
    A = np.diag([-1.0, -1e5])
    f = lambda t, y: A @ y  # noqa: E731
    jac_calls = []

    def jac(t, y):
        jac_calls.append(t)
        return A

    for name, rec in INTEGRATORS.items():
        if rec.compiled:
            with pytest.raises(ValueError, match="simulate"):
                make_integrator(name, f, 0.0, np.ones(2), 1.0)
            continue
        settings = resolve_settings(name)
        solver = make_integrator(settings, f, 0.0, np.ones(2), 1e-3, jac=jac)
        assert isinstance(solver, rec.solver_class()), name
        assert settings.solver_class is rec.solver_class(), name
        assert (settings.jacobian == "analytic") == rec.takes_jacobian, name
        if rec.takes_jacobian:
            # the record says the method takes the Jacobian: then it calls ours
            n0 = len(jac_calls)
            solver = make_integrator(settings, f, 0.0, np.ones(2), 1.0, jac=jac)
            while solver.status == "running":
                solver.step()
            assert len(jac_calls) > n0, name


def test_the_records_name_kernels_that_exist():
    for rec in INTEGRATORS.values():
        for v in ("dt_dyn", "nodt_dyn", "dt_pre", "nodt_pre"):
            for k in fast.needed_kernels(rec.kernels, v, v.startswith("dt")):
                assert fast.kernel_signature(k)

    def names(v, has_dt):
        return fast.needed_kernels(INTEGRATORS["rodas4"].kernels, v, has_dt)

    assert "rhs_batch_nodt_pre" in names("nodt_pre", False)
    assert not any(k.startswith("rhs_batch") for k in names("dt_pre", True))


def test_a_new_integrator_is_one_record(monkeypatch, capsys):
    """Registering a record is all it takes: simulate(), the CLI and the JSON know it."""
    monkeypatch.setitem(
        INTEGRATORS,
        "rk23",
        IntegratorRecord(
            "rk23", "adaptive", "Bogacki-Shampine 3(2), scipy", lambda: RK23, default_rtol=1e-3
        ),
    )
    scene = scene_from_dict(SHORT, source="<short>")
    r = simulate(scene, integrator="rk23")
    assert r.integrator == "rk23" and r.settings["rtol"] == 1e-3
    assert r.settings["jacobian"] == "none" and r.steps > 0
    rc = cli.main(["simulate", str(ROOT / "config/scenes/table2.yaml"), "--integrator", "bogus"])
    assert rc == cli.EXIT_USAGE and "rk23" in capsys.readouterr().err  # listed as known


def test_no_consumer_compares_the_integrator_name_to_literals():
    """fast.preload, simulate, make_stepper, the steppers, make_integrator and the hardware ask
    the record (kind, takes_jacobian, stability, kernels) instead."""
    literal = re.compile(
        r"""(==|!=)\s*["'](rk4|rosenbrock_w2|rk45|dop853|radau|bdf|lsoda|"""
        r"""rodas4)["']|in\s*\(["'](radau|bdf|lsoda|rk4|rodas4)|"""
        r"""in STABILITY_FUNCTIONS|DEFAULT_STEP_S\["""
    )
    files = [
        "core/fast.py",
        "core/simulation.py",
        "core/steppers.py",
        "core/hardware.py",
        "core/integrators/__init__.py",
        "core/validity.py",
        "cli.py",
    ]
    for f in files:
        text = (ROOT / "soft_gripper" / f).read_text()
        assert not literal.search(text), (f, literal.search(text).group(0))


# ----------------------------------------------------------------------------- the Jacobian
def test_radau_through_simulate_runs_the_analytic_jacobian_by_default():
    """issue 17: simulate() passed no Jacobian to radau (jacobian=False by default), so scipy
    differentiated numerically.  The default run must be the analytic run, counter for counter."""
    scene = scene_from_dict(SHORT, source="<short>")
    default = simulate(scene, integrator="radau", rtol=1e-6)
    analytic = simulate(scene, integrator="radau", rtol=1e-6, jacobian="analytic")
    fd = simulate(scene, integrator="radau", rtol=1e-6, jacobian="finite-difference")
    assert default.settings["jacobian"] == "analytic" == default.to_json()["jacobian"]
    assert fd.settings["jacobian"] == "finite-difference"
    assert (default.njev, default.nlu, default.nfev, default.steps) == (
        analytic.njev,
        analytic.nlu,
        analytic.nfev,
        analytic.steps,
    )
    # the finite-difference run is another run (scipy's own num_jac): other counters
    assert (fd.nfev, fd.njev, fd.nlu) != (default.nfev, default.njev, default.nlu)
    np.testing.assert_allclose(default.samples, analytic.samples, rtol=0, atol=0)


def test_cli_json_says_which_jacobian_ran(capsys, tmp_path):
    short = tmp_path / "short.yaml"
    short.write_text(yaml.safe_dump(SHORT))
    for extra, expected in (
        ([], "analytic"),
        (["--jacobian", "finite-difference"], "finite-difference"),
        (["--integrator", "rk45"], "none"),
        (["--integrator", "rodas4"], "analytic"),
    ):
        argv = ["simulate", str(short), "--integrator", "radau", "--json"] + extra
        rc = cli.main(argv)
        d = json.loads(capsys.readouterr().out)
        assert rc == 0, argv
        assert d["jacobian"] == expected == d["settings"]["jacobian"], argv


def test_the_hardware_path_takes_the_analytic_jacobian_by_default():
    scene = load_scene("table2")
    for name in ("rosenbrock_w2", "radau"):
        assert SimulatedGripper(scene, integrator=name).settings.jacobian == "analytic"
    sim = SimulatedGripper(scene, integrator="radau", jacobian="finite-difference")
    assert sim.settings.jacobian == "finite-difference"
    with pytest.raises(ValueError, match="rodas4"):
        SimulatedGripper(scene, integrator="rodas4")
