"""Shipped scenes load; bad scenes are refused by file/key/value; leaving validity is diagnosed."""

import dataclasses
import math

import numpy as np
import pytest
import yaml

from soft_gripper.core.equilibrium import EquilibriumSolver
from soft_gripper.core.scene import ForcePulse, Motion, SceneError
from soft_gripper.core.simulation import simulate
from soft_gripper.core.validity import SimulationError
from soft_gripper.io.scene_files import config_dir, load_scene

SHIPPED = sorted(p.stem for p in (config_dir() / "scenes").glob("*.yaml"))


def test_the_required_scenes_are_shipped():
    for name in ("table2", "external_force", "no_tangential", "radial", "fingertip_press"):
        assert name in SHIPPED


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scene_loads(name):
    s = load_scene(name)
    assert s.name == name


def test_default_scene_is_table2_with_table_I_and_II():
    s = load_scene()
    assert s.name == "table2" and s.gripper.E == 0.232e6 and s.pid.p == 300.0
    assert [tuple(round(math.degrees(v)) for v in m.theta_d) for m in s.motions] == [
        (6, 6),
        (20, -10),
        (-2, 13),
        (-10, 20),
        (-7, 17),
        (17, -7),
        (-15, 25),
        (5, 5),
    ]
    assert all(m.duration_s == 1.0 for m in s.motions)


def write(tmp_path, data, name="bad.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize(
    "data,key,value",
    [
        ({"gripper": {"E": 0.0}}, "gripper.E", "0.0"),
        ({"gripper": {"E": -5.0}}, "gripper.E", "-5.0"),
        ({"gripper": {"m": -0.3}}, "gripper.m", "-0.3"),
        ({"gripper": {"a": 0.06}}, "gripper.a", "0.06"),  # a > W_obj
        ({"gripper": {"youngs": 1.0}}, "gripper.youngs", "1.0"),  # unknown key
        ({"colour": "red"}, "colour", "red"),
        ({"effects": {"fingertip_model": "hertz"}}, "effects.fingertip_model", "hertz"),
        ({"effects": {"gravity": "yes"}}, "effects.gravity", "yes"),
        ({"schedule": {"motions_deg": [[6, 6], [45, 0]]}}, "schedule.motions_deg[1][0]", "45"),
        (
            {"schedule": {"motions_deg": [{"hold_s": 1.0}]}},
            "schedule.motions_deg[0].theta_deg",
            "None",
        ),
        ({"schedule": {"motions_deg": [[6]]}}, "schedule.motions_deg[0]", "[6]"),
        ({"schedule": {"hold_s": -1}}, "schedule.hold_s", "-1"),
        ({"initial_state": {"theta1_deg": 50}}, "initial_state.theta1_deg", "50"),
        (
            {"external_force": [{"t_start_s": 1.0, "t_end_s": 2.0}]},
            "external_force[0].force_N",
            "None",
        ),
        (
            {
                "effects": {"external_force": True},
                "external_force": [{"t_start_s": 2.0, "t_end_s": 1.0, "force_N": [1, 0]}],
            },
            "external_force[0].t_end_s",
            "1.0",
        ),
        ({"integrator": {"name": "euler"}}, "integrator.name", "euler"),
        ({"pid": {"d": -14}}, "pid.d", "-14"),
    ],
)
def test_bad_scene_is_refused_naming_file_key_and_value(tmp_path, data, key, value):
    p = write(tmp_path, data)
    with pytest.raises(SceneError) as ei:
        load_scene(p)
    msg = str(ei.value)
    assert str(p) in msg and key in msg and value in msg, msg


def test_invalid_yaml_and_missing_file(tmp_path):
    p = tmp_path / "broken.yaml"
    p.write_text("gripper: {E: [1, 2\n")
    with pytest.raises(SceneError, match="broken.yaml.*not valid YAML"):
        load_scene(p)
    with pytest.raises(FileNotFoundError, match="nosuch"):
        load_scene("nosuch")


def test_opening_the_fingers_stops_with_a_contact_lost_diagnosis():
    s = dataclasses.replace(
        load_scene(), motions=(Motion((0.1, 0.1), 1.0), Motion((-0.15, -0.15), 1.0))
    )
    with pytest.raises(SimulationError) as ei:
        simulate(s, integrator="radau", rtol=1e-6)
    d = ei.value.diagnosis
    assert d.quantity == "dn" and d.fingertip in ("right", "left")
    assert 1.0 < d.time_s < 1.5 and d.value < d.limit
    assert "contact lost" in str(ei.value) and f"{d.time_s:.6f}" in str(ei.value)
    # the partial result holds the samples up to the stop, and only those
    part = ei.value.partial
    assert part.samples[-1, 0] <= d.time_s and part.samples[-1, 0] > 1.0


def test_external_force_rotates_the_object_and_it_returns():
    """Figs. 12-13: joints fixed, a push rotates the object ccw; released, it returns."""
    s = dataclasses.replace(
        load_scene("external_force"),
        motions=(Motion((math.radians(6), math.radians(6)), 1.6),),
        forces=(ForcePulse(0.6, 0.9, (-2.0, 0.0), (0.0, 0.03)),),
    )
    r = simulate(s, integrator="radau", rtol=1e-7)
    t, th = r.column("t"), r.column("theta")
    before, during = th[np.searchsorted(t, 0.6) - 1], th[np.searchsorted(t, 0.9) - 1]
    # regression threshold: measured 0.45 deg (this run, radau rtol 1e-7, commit 3bf8e15);
    # 0.3 deg only asserts a clear ccw rotation, the sign being the physics checked here
    assert math.degrees(during - before) > 0.3
    # released: back to the orientation it had, within the velocity-level rolling drift
    assert th[-1] == pytest.approx(before, abs=1e-7)


def test_radial_model_object_cannot_rotate_under_an_external_force():
    """With the radial model (no tangential deformation) the rolling constraints at fixed
    joints fix the orientation (docs/model.md §8): the push translates the object but does not
    rotate it -- unlike the observation of Fig. 4, which is the paper's argument."""
    base = load_scene("external_force")
    s = dataclasses.replace(
        base,
        effects=dataclasses.replace(base.effects, fingertip_model="radial"),
        motions=(Motion((math.radians(6), math.radians(6)), 1.0),),
        forces=(ForcePulse(0.5, 0.7, (-2.0, 0.0), (0.0, 0.03)),),
    )
    r = simulate(s, integrator="radau", rtol=1e-6)
    t, th, x = r.column("t"), r.column("theta"), r.column("x")
    sel = (t > 0.5) & (t < 0.7)
    assert np.abs(th[sel]).max() < 1e-8  # no rotation (1e-8 rad: rolling drift)
    assert np.abs(x[sel]).max() > 2e-5  # but it is pushed sideways
    assert abs(x[-1]) < 1e-8  # and comes back


def test_radial_model_orientation_follows_the_joint_angles():
    """The paper claims the radial model cannot regulate orientation; with rolling constraints
    in this model it does: the settled theta_obj changes with the joint angles, as in the
    parallel model (compare no_tangential: the same theta, set by rolling alone)."""
    s = load_scene("radial")
    s = dataclasses.replace(s, motions=s.motions[:2])
    r = simulate(s, integrator="radau", rtol=1e-6)
    assert r.system.ny == 16 and "dt1" not in r.system.coordinate_names
    assert r.motions[1].pose[2] > math.radians(3)  # measured 3.58 deg at (3.47, 7.43)
    # Independently (another model and method): the parallel model without d_t, solved
    # statically at the same joint angles, has the same orientation -- in both, rolling
    # alone sets theta (docs/model.md §8)
    nt = load_scene("no_tangential")
    eq = EquilibriumSolver(nt.gripper, nt.effects, nt.kappa(), initial_pose=nt.initial_pose)
    assert r.motions[1].pose[2] == pytest.approx(eq.solve(*r.motions[1].theta).theta, abs=1e-6)


def test_fingertip_press_scene_tabulates_both_models():
    from soft_gripper.io.results import press_table

    tab = press_table(load_scene("fingertip_press"))
    par, rad = np.array(tab["parallel_N"]), np.array(tab["radial_N"])
    assert par.shape == rad.shape == (4, 17)
    assert np.all(par >= rad - 1e-12)  # 1/cos >= 1: equal only at theta_p = 0
    np.testing.assert_allclose(par[:, 8], rad[:, 8], rtol=1e-15)
