"""Grasp loss with ``on_grasp_loss: release``: the object falls, the fingers go on (issue 21).

Expected values come from outside the code under test: the ballistic closed form of a
free body under gravity, the closed form of the unloaded finger under PD control
(a second-order linear ODE), the first sample of a run without the friction limit whose
friction demand exceeds ``mu``, and the samples of the same scene under ``stop``.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from soft_gripper.core.release import FreeBody, ballistic
from soft_gripper.core.scene import SceneError
from soft_gripper.core.scene import scene_from_dict as load
from soft_gripper.core.simulation import simulate
from soft_gripper.core.validity import (
    GraspLossPolicy,
    SimulationError,
    TensionPolicy,
    friction_ratio,
)
from soft_gripper.io.scene_files import load_scene

HARD = Path(__file__).resolve().parents[2] / "config" / "scenes" / "hard"


def _scene(name):
    return load_scene(str(HARD / f"{name}.yaml"))


@pytest.fixture(scope="module")
def opens():
    return simulate(_scene("contact_opens"), on_grasp_loss="release")


@pytest.fixture(scope="module")
def under_gravity():
    return simulate(_scene("release_under_gravity"), on_grasp_loss="release")


@pytest.fixture(scope="module")
def friction():
    return simulate(_scene("friction_limit"), on_grasp_loss="release")


@pytest.fixture(scope="module")
def cap_edge():
    return simulate(_scene("cap_edge_push"), on_grasp_loss="release")


def _tension_scene():
    """Table II with ``validity.tension.policy: stop`` (motion 7 pulls, test_diagnoses)."""
    return dataclasses.replace(load_scene("table2"), tension=TensionPolicy("stop"))


@pytest.fixture(scope="module")
def tension():
    return simulate(_tension_scene(), on_grasp_loss="release")


def _after(r):
    S = r.samples
    return S[S[:, 0] > r.release.t_s]


def _columns():
    from soft_gripper.core.simulation import SAMPLE_COLUMNS

    return SAMPLE_COLUMNS


def _c(S, name):
    return S[:, _columns().index(name)]


def _object_energy(r, S):
    p = r.scene.gripper
    g = p.g if r.scene.effects.gravity else 0.0
    return (
        0.5 * p.m * (_c(S, "xd") ** 2 + _c(S, "yd") ** 2)
        + 0.5 * p.I_obj * _c(S, "thetad") ** 2
        + p.m * g * _c(S, "y")
    )


@pytest.mark.parametrize(
    "fixture, quantity",
    [
        ("opens", "dn"),
        ("under_gravity", "integrator"),
        ("friction", "friction"),
        ("cap_edge", "cap_edge_angle"),
        ("tension", "tension"),
    ],
)
def test_the_run_goes_on_after_the_grasp_loss_and_says_why(request, fixture, quantity):
    r = request.getfixturevalue(fixture)
    assert r.diagnosis is None
    assert r.release is not None and r.release.cause.quantity == quantity
    # samples continue on the grid to the end of the schedule
    assert r.samples[-1, 0] == pytest.approx(r.scene.duration_s)
    assert np.allclose(np.diff(r.samples[:, 0]), 1.0 / r.scene.sample_rate_hz)
    starts = r.scene.motion_starts()
    k = r.release.motion
    assert starts[k - 1] <= r.release.t_s < starts[k - 1] + r.scene.motions[k - 1].duration_s
    assert [m.released for m in r.motions] == [m.index >= k for m in r.motions]
    j = r.to_json()
    assert j["release"]["t_s"] == r.release.t_s and j["release"]["motion"] == k
    assert j["motions"][k - 1]["released"] and j["motions"][k - 1]["dn_m"] == [None, None]


@pytest.mark.parametrize("fixture", ["opens", "under_gravity", "friction", "cap_edge", "tension"])
def test_the_released_object_follows_the_ballistic_closed_form(request, fixture):
    r = request.getfixturevalue(fixture)
    rec, p = r.release, r.scene.gripper
    g = p.g if r.scene.effects.gravity else 0.0
    S = _after(r)
    (x0, y0, th0), (vx, vy, w) = rec.pose, rec.velocity
    # the closed form, written here from the textbook, until the centre reaches the floor
    tau_land = (vy + math.sqrt(vy * vy + 2 * g * (y0 - rec.floor_y_m))) / g
    assert rec.landing_time_s == pytest.approx(rec.t_s + tau_land, rel=1e-12)
    tau = np.minimum(S[:, 0], rec.t_s + tau_land) - rec.t_s
    np.testing.assert_allclose(_c(S, "x"), x0 + vx * tau, atol=1e-12)
    np.testing.assert_allclose(_c(S, "y"), y0 + vy * tau - 0.5 * g * tau**2, atol=1e-12)
    np.testing.assert_allclose(_c(S, "theta"), th0 + w * tau, atol=1e-12)
    flying = S[:, 0] < rec.landing_time_s
    np.testing.assert_allclose(_c(S, "yd")[flying], vy - g * tau[flying], atol=1e-12)
    # on the floor: at rest there; the motions ending after the landing say dropped
    assert np.all(_c(S, "y")[~flying] == rec.floor_y_m)
    assert np.all(_c(S, "xd")[~flying] == 0) and np.all(_c(S, "thetad")[~flying] == 0)
    for m in r.motions:
        assert m.dropped == (m.t_end_s >= rec.landing_time_s)
    # no contact after the release
    assert np.all(_c(S, "lam1H") == 0) and np.all(np.isnan(_c(S, "dn1")))


@pytest.mark.parametrize("fixture", ["opens", "under_gravity", "friction", "cap_edge", "tension"])
def test_the_release_state_is_the_held_trajectory_at_the_release(request, fixture):
    """The object's state at the switch continues the held samples: no jump of pose,
    velocity or kinetic + potential energy at the release."""
    r = request.getfixturevalue(fixture)
    rec, S = r.release, r.samples
    held = S[S[:, 0] <= rec.t_s + 1e-12]
    a, b = held[-2], held[-1]
    dt = rec.t_s - b[0]
    h = b[0] - a[0]
    p = r.scene.gripper
    g = p.g if r.scene.effects.gravity else 0.0
    # a floor of 1e-4 of the object's speed for every component: a release under load
    # stops where the equations are singular (docs/model.md §9), and there the components
    # a symmetric grasp keeps at zero (x, theta) carry rounding that the singularity has
    # amplified (1e-10 with the reference right-hand side, 8e-8 m/s with the compiled
    # one, which differs from it by rounding only: test/core/test_compiled_ode_path.py)
    speed = float(np.hypot(*rec.velocity[:2]))
    for k, name in enumerate(("x", "y", "theta")):
        v_b = b[_columns().index(name + "d")]
        # a first-order extrapolation over the gap dt (< one sample interval): while the
        # contact lets go the acceleration moves from the held one towards free fall, so
        # its change over dt is bounded by |acc| + g (0 when the release is at a sample)
        acc = (v_b - a[_columns().index(name + "d")]) / h
        bound = abs(acc) + (g if name == "y" else abs(acc))
        assert rec.pose[k] == pytest.approx(
            b[_columns().index(name)] + v_b * dt, abs=bound * dt * dt + 1e-12
        )
        assert rec.velocity[k] == pytest.approx(
            v_b + acc * dt, abs=bound * dt + 1e-9 + 1e-4 * speed
        )
    E_held = _object_energy(r, held[-2:])
    E_free = _object_energy(r, _after(r))
    flying = _after(r)[:, 0] < rec.landing_time_s
    # free flight conserves the object's energy ...
    np.testing.assert_allclose(E_free[flying], E_free[0], rtol=0, atol=1e-12)
    # ... which continues the held grasp's: the change from the last held sample is what
    # the held power (E_held's rate) does over the gap, within that much again
    rate = (E_held[1] - E_held[0]) / h
    gap = _after(r)[0, 0] - held[-1, 0]
    assert abs(E_free[0] - E_held[1]) <= 2 * abs(rate) * gap + 1e-9


def _pd_closed_form(p, gains, theta0, omega0, theta_d, tau):
    """I θ̈ + K_D θ̇ + K_P (θ − θ_d) = 0 (no load, K_I = 0): sum of two exponentials."""
    I, kd, kp = p.I_f, gains.d, gains.p
    disc = kd * kd - 4 * I * kp
    assert disc > 0  # the scenes' gains are overdamped on the bare finger
    r1, r2 = (-kd + math.sqrt(disc)) / (2 * I), (-kd - math.sqrt(disc)) / (2 * I)
    e0 = theta0 - theta_d
    B = (omega0 - r1 * e0) / (r2 - r1)
    A = e0 - B
    return theta_d + A * np.exp(r1 * tau) + B * np.exp(r2 * tau)


def _pid_closed_form(p, gains, theta0, omega0, z0, theta_d, tau):
    """I θ̈ = −K_P e − K_D θ̇ − K_I z, ż = e (no load, no clamp): the linear system
    x = (e, θ̇, z), ẋ = A x, solved by its matrix exponential."""
    from scipy.linalg import expm

    I, kd, kp, ki = p.I_f, gains.d, gains.p, gains.i
    A = np.array([[0.0, 1.0, 0.0], [-kp / I, -kd / I, -ki / I], [1.0, 0.0, 0.0]])
    x0 = np.array([theta0 - theta_d, omega0, z0])
    return theta_d + np.array([(expm(A * t) @ x0)[0] for t in tau])


def _held_integral(r, name):
    """z = ∫ (θ − θ_d) dt over the held samples (trapezoid, 1 kHz).

    Its error (measured 1.8e-4 rad·s on the tension run, mostly from the set-point steps
    between two samples) moves the unloaded finger by K_I δz / K_P ≈ 6e-8 rad.
    """
    S = r.samples[r.samples[:, 0] <= r.release.t_s + 1e-12]
    e = _c(S, name) - _c(S, name + "_ref")
    return float(np.sum(0.5 * (e[1:] + e[:-1]) * np.diff(S[:, 0])))


@pytest.mark.parametrize("fixture", ["under_gravity", "friction", "cap_edge", "tension"])
def test_the_fingers_after_release_follow_the_unloaded_closed_loop(request, fixture):
    r = request.getfixturevalue(fixture)
    assert math.isinf(r.scene.pid.u_clamp) and math.isinf(r.scene.pid.i_clamp)
    rec, S = r.release, _after(r)
    k = rec.motion - 1
    end = r.scene.motion_starts()[k] + r.scene.motions[k].duration_s
    S = S[S[:, 0] <= end + 1e-12]  # the set-point of the release's motion
    tau = S[:, 0] - rec.t_s
    # the released fingers are integrated at the scene's tolerance: ten times it, relative
    # to the distance still to go
    tol = 10 * r.settings["rtol"]
    for i, name in enumerate(("theta1", "theta2")):
        theta_d = r.scene.motions[k].theta_d[i]
        if r.scene.pid.i == 0:
            want = _pd_closed_form(
                r.scene.gripper, r.scene.pid, rec.joints[i], rec.joint_rates[i], theta_d, tau
            )
        else:  # Table II's K_I: the integral the held grasp built up goes on acting
            z0 = _held_integral(r, name)
            form = [
                _pid_closed_form(
                    r.scene.gripper, r.scene.pid, rec.joints[i], rec.joint_rates[i], z, theta_d, tau
                )
                for z in (z0, 0.0)
            ]
            want = form[0]
            # it moves the bare finger by ~K_I z / K_P (3e-5 rad here, below the tolerance
            # below): the samples follow the form with it, not the one without (measured
            # 2.3e-6 against 2.9e-5 rad)
            err = [np.max(np.abs(_c(S, name) - f)) for f in form]
            assert err[0] < 0.2 * err[1], err
        # tol of the distance to go, or where that is rounding (a joint released at its
        # set-point, 3e-12 rad off), 1e-3 of the released fingers' atol (rtol 1e-6 * 1e-3)
        scale = max(abs(rec.joints[i] - theta_d), 1e-9)
        np.testing.assert_allclose(_c(S, name), want, rtol=0, atol=max(tol * scale, 1e-12))
    if fixture == "friction":  # the fingers reach their set-point without the load
        th = np.array([_c(S, "theta1")[-1], _c(S, "theta2")[-1]])
        np.testing.assert_allclose(th, r.scene.motions[k].theta_d, atol=1e-5)


def test_prescribed_fingers_keep_their_schedule_after_release(opens):
    S = _after(opens)
    want = np.array([opens.scene.joint_schedule(float(t))[:4] for t in S[:, 0]])
    np.testing.assert_allclose(
        S[:, [_columns().index(n) for n in ("theta1", "theta2", "theta1d", "theta2d")]],
        want,
        atol=1e-15,
    )


def test_a_low_mu_releases_at_the_first_sample_whose_friction_demand_exceeds_it(friction):
    sc = _scene("friction_limit")
    free = simulate(dataclasses.replace(sc, grasp_loss=GraspLossPolicy()))  # no mu
    S = free.samples
    lamH = S[:, [_columns().index("lam1H"), _columns().index("lam2H")]]
    lamN = S[:, [_columns().index("lam1N"), _columns().index("lam2N")]]
    demand = np.where(lamN == 0, 0.0, friction_ratio(lamH, lamN)).max(axis=1)
    first = int(np.flatnonzero(demand > sc.grasp_loss.mu)[0])
    assert first > 0
    assert friction.release.t_s == pytest.approx(S[first, 0], abs=1e-12)
    # up to it the samples are those of the unlimited run (the same integration)
    held = friction.samples[friction.samples[:, 0] <= friction.release.t_s + 1e-12]
    np.testing.assert_allclose(held[:-1], S[:first], rtol=1e-9, atol=1e-12)
    # the last one ends the piece integrated again up to it: the same within the tolerance
    np.testing.assert_allclose(held[-1], S[first], rtol=1e-6, atol=1e-9)
    # and under stop the run ends there with the friction diagnosis
    with pytest.raises(SimulationError) as e:
        simulate(sc)
    d = e.value.diagnosis
    assert (d.quantity, d.time_s, d.limit) == ("friction", S[first, 0], sc.grasp_loss.mu)
    assert e.value.partial.samples[-1, 0] == pytest.approx(S[first, 0])


def test_release_without_a_grasp_loss_is_the_stop_run():
    sc = load_scene("table2")
    sc = dataclasses.replace(sc, motions=sc.motions[:2])
    a = simulate(sc)
    b = simulate(sc, on_grasp_loss="release")
    assert b.release is None and a.release is None
    np.testing.assert_array_equal(a.samples, b.samples)


def test_stop_keeps_the_diagnosis_of_contact_opens():
    with pytest.raises(SimulationError) as e:
        simulate(_scene("contact_opens"))
    assert (e.value.diagnosis.quantity, e.value.diagnosis.fingertip) == ("dn", "right")
    assert e.value.partial.release is None


def test_numerical_failures_still_stop_under_release():
    """A diagnosis that is not a grasp loss (here: rk4's refused step) is not a release."""
    with pytest.raises(SimulationError) as e:
        simulate(_scene("contact_opens"), integrator="rk4", step_s=1e-2, on_grasp_loss="release")
    assert e.value.diagnosis.quantity == "step_size"


def test_the_ballistic_closed_form_lands_on_the_floor():
    body = FreeBody(1.0, (0.0, 0.5, 0.0), (1.0, 2.0, 3.0), 9.81, 0.0)
    t_land = body.landing_time_s
    pose, vel, landed = ballistic(body, np.array([1.0, t_land - 1e-9, t_land, t_land + 1]))
    assert 0.5 + 2 * (t_land - 1) - 0.5 * 9.81 * (t_land - 1) ** 2 == pytest.approx(0, abs=1e-12)
    assert list(landed) == [False, False, True, True]
    assert pose[-1, 1] == 0.0 and pose[-1, 0] == pytest.approx(t_land - 1)
    assert np.all(vel[2:] == 0)
    assert FreeBody(0, (0, 1, 0), (0, 1, 0), 0.0, 0.0).landing_time_s == math.inf


@pytest.mark.parametrize(
    "key, value, words",
    [
        ("on_grasp_loss", "drop", "stop, release"),
        ("mu", 0.0, "> 0"),
        ("mu", "high", "finite number"),
        ("floor_y_m", float("nan"), "finite number"),
    ],
)
def test_bad_grasp_loss_keys_are_refused_naming_the_key(key, value, words):
    with pytest.raises(SceneError) as e:
        load({"name": "x", "validity": {key: value}}, source="bad.yaml")
    msg = str(e.value)
    assert f"validity.{key}" in msg and "bad.yaml" in msg and words in msg


def test_the_grasp_loss_keys_are_read():
    sc = load(
        {"name": "x", "validity": {"on_grasp_loss": "release", "mu": 0.3, "floor_y_m": -0.5}},
        source="ok.yaml",
    )
    assert sc.grasp_loss == GraspLossPolicy("release", 0.3, -0.5)
    assert load({"name": "x"}).grasp_loss == GraspLossPolicy("stop", None, None)


def _held_hardware(**kw):
    from soft_gripper.core.hardware import SimulatedGripper

    sc = load_scene("table2")
    g = dataclasses.replace(sc.gripper, I_f=sc.gripper.I_f + 0.05)  # gripper_sim's default
    sc = dataclasses.replace(sc, gripper=g, initial_grasp=tuple(np.radians([6.0, 6.0])))
    return SimulatedGripper(sc, **kw)


def test_the_simulated_hardware_drops_the_object_and_its_fingers_go_on():
    from soft_gripper.core.hardware import sampled_loop
    from soft_gripper.core.pid import Pid

    sim = _held_hardware(on_grasp_loss="release")
    refs = [(0.0, np.radians([6.0, 6.0])), (0.1, np.radians([-5.0, -5.0]))]
    t, q, pose, fault = sampled_loop(sim, Pid(sim.scene.pid), refs, 1.0)
    assert fault is None and t[-1] == pytest.approx(1.0)
    assert sim.released and sim.release.quantity == "dn"
    assert "pad contact opened" in sim.release_text() and "on the floor" in sim.release_text()
    np.testing.assert_allclose(q[-1], np.radians([-5.0, -5.0]), atol=1e-5)
    assert np.all(sim.contact_wrenches() == 0)
    # free fall between the periods: the second difference of y is -g T² (T = 1 ms)
    k0 = int(np.searchsorted(t, sim.release.time_s)) + 1
    y = pose[:, 1]
    flying = np.flatnonzero(y > sim._body.floor_y_m)
    k1 = flying[flying >= k0].max()
    d2 = y[k0 : k1 - 1] - 2 * y[k0 + 1 : k1] + y[k0 + 2 : k1 + 1]
    np.testing.assert_allclose(d2, -sim.scene.gripper.g * 1e-6, rtol=1e-9)
    assert y[-1] == sim._body.floor_y_m == pytest.approx(sim.scene.initial_pose[1] - 0.1)
    sim.reset()
    assert not sim.released and sim.object_pose()[1] > 0.06
    np.testing.assert_allclose(sim.joint_positions(), np.radians([6.0, 6.0]), atol=1e-12)


def test_the_simulated_hardware_under_stop_still_faults():
    from soft_gripper.core.hardware import sampled_loop
    from soft_gripper.core.pid import Pid

    sim = _held_hardware()  # the scene's policy: stop
    refs = [(0.0, np.radians([6.0, 6.0])), (0.1, np.radians([-5.0, -5.0]))]
    *_, fault = sampled_loop(sim, Pid(sim.scene.pid), refs, 1.0)
    assert fault is not None and fault.quantity == "dn" and not sim.released


def test_the_cli_reports_the_release_in_the_table_and_the_json(capsys):
    import json

    from soft_gripper import cli

    path = str(HARD / "friction_limit.yaml")
    assert cli.main(["simulate", path, "--on-grasp-loss", "release"]) == 0
    out = capsys.readouterr().out
    assert "object released at t = 0.545000 s in motion 2: left pad slipped" in out
    assert "on the floor (y = -23.8 mm)" in out and "dropped at the end of motion 2" in out
    assert cli.main(["simulate", path, "--on-grasp-loss", "release", "--json"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert j["diagnosis"] is None and j["release"]["motion"] == 2
    assert j["release"]["diagnosis"]["quantity"] == "friction"
    assert [m["released"] for m in j["motions"]] == [False, True]
    assert [m["dropped"] for m in j["motions"]] == [False, True]
    assert cli.main(["simulate", path]) == 1  # the scene's own policy: stop
    assert "friction demand" in capsys.readouterr().err


def _first_tension_sample(S, policy):
    """Index of the first sample at which a normal force has stayed below −tolerance for
    longer than ``min_duration_s`` (each sample counts one interval), or None."""
    dt = S[1, 0] - S[0, 0]
    lam = np.c_[_c(S, "lam1H"), _c(S, "lam2H")]
    run = np.zeros(2)
    for k in range(len(S)):
        run = np.where(lam[k] < -policy.tolerance_N, run + dt, 0.0)
        if np.any(run > policy.min_duration_s + 1e-12):
            return k
    return None


def test_a_tension_beyond_a_stop_policy_releases_where_it_outlasts_the_policy(tension):
    """Expected: the first sample of the same scene under ``warn`` (the run goes on, no
    release) at which a pad's pull has lasted longer than the policy allows."""
    sc = _tension_scene()
    warn = simulate(load_scene("table2"))  # policy warn: flagged, not stopped
    S = warn.samples
    first = _first_tension_sample(S, sc.tension)
    assert first is not None and S[first, 0] > 6.0  # in motion 7 (test_diagnoses)
    rec = tension.release
    assert rec.cause.quantity == "tension" and rec.motion == 7
    assert rec.t_s == pytest.approx(S[first, 0], abs=1e-12)
    tip = int(np.argmin(S[first, [_columns().index("lam1H"), _columns().index("lam2H")]]))
    assert rec.cause.fingertip == ("right", "left")[tip]
    # up to it the samples are the warn run's (the same integration); the last one ends the
    # piece integrated again up to it: its state agrees within the scene's tolerance (1e-4)
    held = tension.samples[tension.samples[:, 0] <= rec.t_s + 1e-12]
    np.testing.assert_allclose(held[:-1], S[:first], rtol=1e-9, atol=1e-12)
    state = [_columns().index(n) for n in ("x", "y", "theta", "theta1", "theta2")]
    state += [_columns().index(n + "d") for n in ("x", "y", "theta", "theta1", "theta2")]
    tol = 10 * tension.settings["rtol"]
    np.testing.assert_allclose(held[-1, state], S[first, state], rtol=tol, atol=1e-9)
    # motions 7 and 8 report the fingers: the object was let go in motion 7
    assert [m.released for m in tension.motions] == [False] * 6 + [True, True]
    # and under stop the run still ends there with the tension diagnosis
    with pytest.raises(SimulationError) as e:
        simulate(sc)
    assert (e.value.diagnosis.quantity, e.value.diagnosis.time_s) == ("tension", rec.t_s)


def _cap_angles(S, a):
    """|θ_p| + arccos(1 − d_n/a) of both pads at the samples (docs/model.md §9), rad;
    θ_p1 = θ1 − θ, θ_p2 = θ2 + θ."""
    th = _c(S, "theta")
    thp = np.c_[_c(S, "theta1") - th, _c(S, "theta2") + th]
    dn = np.c_[_c(S, "dn1"), _c(S, "dn2")]
    return np.abs(thp) + np.arccos(1 - dn / a)


def test_the_cap_edge_releases_where_stop_ends_the_run(cap_edge):
    """Expected: the time of the ``stop`` run's diagnosis (the same integration), with every
    held sample's cap angle, computed here from its d_n and angles, below 90 deg."""
    sc = _scene("cap_edge_push")
    with pytest.raises(SimulationError) as e:
        simulate(sc)
    d = e.value.diagnosis
    rec = cap_edge.release
    assert (d.quantity, d.fingertip) == ("cap_edge_angle", "right") and d.value >= math.pi / 2
    assert rec.cause == d and rec.t_s == d.time_s and rec.motion == 2
    held = cap_edge.samples[cap_edge.samples[:, 0] <= rec.t_s + 1e-12]
    part = e.value.partial.samples
    np.testing.assert_array_equal(held[: len(part)], part)
    # stop's samples end with the last step inside the region; the sample times between it
    # and the release (inside the step that left it) are held too, not the free flight
    assert held[-1, 0] == pytest.approx(math.floor(rec.t_s * 1e3) * 1e-3, abs=1e-12)
    cap = _cap_angles(held, sc.gripper.a)
    assert np.all(cap < math.pi / 2)
    # the right pad's cap is the one approaching the edge as the release comes
    assert cap[-1, 0] > cap[-1, 1] and math.degrees(cap[-1, 0]) > 88.0
    # after it no pad, no cap: deformations NaN, contact forces zero
    S = _after(cap_edge)
    assert np.all(np.isnan(_c(S, "dn1"))) and np.all(_c(S, "lam2N") == 0)


def _friction_hardware_scene():
    """friction_limit as gripper_sim runs it: the actuator inertia added, held at (6, 6) deg."""
    sc = _scene("friction_limit")
    g = dataclasses.replace(sc.gripper, I_f=sc.gripper.I_f + 0.05)  # gripper_sim's default
    return dataclasses.replace(sc, gripper=g, initial_grasp=tuple(np.radians([6.0, 6.0])))


def test_the_simulated_hardware_releases_where_the_friction_demand_first_exceeds_mu():
    """Expected values from the same sampled loop without ``mu``: the first period whose
    friction demand |λN|/λH exceeds it; after it the object's ballistic closed form from
    that period's state, and the unloaded fingers under the same sampled PID stepped here
    exactly (I θ̈ = u held over each period)."""
    import copy

    from soft_gripper.core.hardware import SimulatedGripper
    from soft_gripper.core.params import PidGains
    from soft_gripper.core.pid import Pid

    sc = _friction_hardware_scene()
    T, n, theta_d = 1e-3, 600, np.radians([10.0, 2.0])
    gains = PidGains(u_clamp=500.0, antiwindup=True)  # pid_controller's defaults
    free, pid_free = (
        SimulatedGripper(dataclasses.replace(sc, grasp_loss=GraspLossPolicy())),
        Pid(gains),
    )
    k_rel = None
    for k in range(n):
        u = pid_free.step(free.joint_positions() - theta_d, free.joint_velocities(), T)
        free.advance(u, T)
        lam = free.evaluation().lam
        if np.max(np.where(lam[2:] == 0, 0.0, np.abs(lam[2:]) / lam[:2])) > sc.grasp_loss.mu:
            k_rel = k
            break
    assert k_rel is not None and 0 < k_rel < n - 1
    nq, ix = free.system.nq, free.system.index
    pose0 = free.object_pose()
    vel0 = np.array([free.y[nq + ix(c)] for c in ("x", "y", "theta")])
    th, om, pid_fingers = free.joint_positions(), free.joint_velocities(), copy.deepcopy(pid_free)

    sim, pid = SimulatedGripper(sc, on_grasp_loss="release"), Pid(gains)
    got = []
    for _ in range(n):
        u = pid.step(sim.joint_positions() - theta_d, sim.joint_velocities(), T)
        sim.advance(u, T)
        got.append((sim.t, *sim.object_pose(), *sim.joint_positions()))
    got = np.array(got)
    assert sim.release.quantity == "friction" and "slipped" in sim.release_text()
    assert sim.release.time_s == pytest.approx((k_rel + 1) * T, abs=1e-12)
    after = got[k_rel + 1 :]
    # the free body: y0 + vy τ − g τ²/2 down to the floor, 0.1 m below the held start
    g, floor = sc.gripper.g, sc.initial_pose[1] - 0.1
    tau_land = (vel0[1] + math.sqrt(vel0[1] ** 2 + 2 * g * (pose0[1] - floor))) / g
    tau = np.minimum(after[:, 0] - sim.release.time_s, tau_land)
    want = np.c_[
        pose0[0] + vel0[0] * tau,
        np.maximum(pose0[1] + vel0[1] * tau - 0.5 * g * tau**2, floor),
        pose0[2] + vel0[2] * tau,
    ]
    np.testing.assert_allclose(after[:, 1:4], want, rtol=0, atol=1e-12)
    assert after[-1, 2] == floor
    # the fingers without the object: exact steps of the bare inertia under the same PID
    I_f, fingers = sc.gripper.I_f, []
    for _ in range(len(after)):
        u = pid_fingers.step(th - theta_d, om, T)
        th, om = th + om * T + 0.5 * u / I_f * T * T, om + u / I_f * T
        fingers.append(th)
    np.testing.assert_allclose(after[:, 4:6], np.array(fingers), rtol=0, atol=1e-12)
    np.testing.assert_allclose(after[-1, 4:6], theta_d, atol=np.radians(0.01))
    assert np.all(sim.contact_wrenches() == 0)
