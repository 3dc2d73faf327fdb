"""The one PID law (docs/model.md M15): closed forms, limits, anti-windup, validation."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from soft_gripper.core import pid as pidmod
from soft_gripper.core.params import ParameterError, PidGains
from soft_gripper.core.pid import Pid, integral_rate, pid_law

PAPER = PidGains()


def test_paper_gains_are_the_defaults():
    assert (PAPER.p, PAPER.d, PAPER.i) == (300.0, 14.0, 0.1)


@given(e=st.floats(-1, 1), r=st.floats(-10, 10), z=st.floats(-1, 1))
def test_law_is_the_papers(e, r, z):
    u, u_unsat = pid_law(PAPER, e, r, z)
    assert u == u_unsat == pytest.approx(-300 * e - 14 * r - 0.1 * z, rel=1e-15, abs=1e-15)


def test_derivative_acts_on_the_measurement_so_a_setpoint_step_gives_no_kick():
    pid = Pid(PAPER)
    u0 = pid.step(np.array([0.0, 0.0]), np.zeros(2), 1e-3)
    u1 = pid.step(np.array([-0.1, -0.1]), np.zeros(2), 1e-3)  # set-point jumps by 0.1 rad
    # only the proportional (+ tiny integral) part reacts: 30 N m, not kd * 0.1/dt = 1400 N m
    np.testing.assert_allclose(u1 - u0, 30.0 + 0.1 * 0.1 * 1e-3, rtol=1e-12)


def test_discrete_integral_and_reset():
    pid = Pid(PidGains(p=0, d=0, i=2.0))
    for _ in range(10):
        u = pid.step([0.5, -0.5], [0, 0], 0.01)
    np.testing.assert_allclose(pid.integral, [0.05, -0.05], rtol=1e-14)
    np.testing.assert_allclose(u, [-0.1, 0.1], rtol=1e-14)
    pid.reset()
    np.testing.assert_array_equal(pid.integral, [0, 0])


def test_saturation_clamp_and_anti_windup():
    g = PidGains(p=100, d=0, i=10, u_clamp=5.0, antiwindup=True)
    pid = Pid(g)
    for _ in range(100):
        u = pid.step([-1.0, 1.0], [0, 0], 0.01)
    np.testing.assert_array_equal(u, [5.0, -5.0])
    # saturated in the error's direction from the first sample: the integral never winds up
    np.testing.assert_array_equal(pid.integral, [0.0, 0.0])
    no_aw = Pid(PidGains(p=100, d=0, i=10, u_clamp=5.0, i_clamp=0.3))
    for _ in range(100):
        no_aw.step([-1.0, 1.0], [0, 0], 0.01)
    np.testing.assert_allclose(no_aw.integral, [-0.3, 0.3])  # held by the clamp
    assert integral_rate(g, -1.0, 0.0, u_unsat=6.0) == 0.0
    assert integral_rate(g, 1.0, 0.0, u_unsat=6.0) == 1.0  # unwinding is allowed


@pytest.mark.parametrize(
    "kw,key",
    [
        (dict(p=-1.0), "pid.p"),
        (dict(d=math.nan), "pid.d"),
        (dict(i=math.inf), "pid.i"),
        (dict(u_clamp=0.0), "pid.u_clamp"),
        (dict(i_clamp=-1.0), "pid.i_clamp"),
        (dict(antiwindup="yes"), "pid.antiwindup"),
    ],
)
def test_invalid_gains_are_refused_by_name(kw, key):
    with pytest.raises(ParameterError) as ei:
        PidGains(**kw)
    assert ei.value.key == key and key in str(ei.value)


def test_gain_update_is_validated_and_keeps_the_old_gains_on_error():
    pid = Pid(PAPER)
    with pytest.raises(ValueError):
        pid.set_gains([PAPER])  # one set for two joints: refused
    assert pid.gains == (PAPER, PAPER)
    new = PidGains(p=100.0)
    pid.set_gains([new, PAPER])
    assert pid.gains[0].p == 100.0
    with pytest.raises(ValueError, match="dt_s"):
        pid.step([0, 0], [0, 0], 0.0)


def test_compiled_and_batched_pid_are_the_one_law():
    """The kernels' pid_torques (per state and batched) agree with pid_law/integral_rate.

    Random errors, rates and integrals around saturation (u_clamp = 2 N·m,
    i_clamp = 0.01 rad·s, anti-windup on) so that every branch is taken.
    """
    from soft_gripper.core import fast
    from soft_gripper.core import pid as pidmod

    g = PidGains(p=300.0, d=14.0, i=50.0, u_clamp=2.0, i_clamp=0.01, antiwindup=True)
    rng = np.random.default_rng(11)
    k = fast.kernels()
    nq = 9
    G = np.array([1.0, g.p, g.d, g.i, g.u_clamp, g.i_clamp, 1.0, 0.05, -0.02])
    branches = set()
    for _ in range(400):
        y = np.zeros(2 * nq + 2)
        y[3:5] = G[7:9] + rng.normal(0, 0.01, 2)
        y[nq + 3 : nq + 5] = rng.normal(0, 0.1, 2)
        y[2 * nq :] = rng.choice([-0.01, 0.0, 0.005, 0.01], 2)
        Ul, out, D = np.zeros(12), np.zeros(2 * nq + 2), np.zeros((2, 4))
        k.pid_torques(y, nq, G, Ul, out, D)
        e, r, z = y[3:5] - G[7:9], y[nq + 3 : nq + 5], y[2 * nq :]
        uv = np.empty((1, 2))
        k.pid_torques_batch(y[None, :], nq, G, np.zeros(12), uv)
        uv = uv[0]
        zv = pidmod.pid_zdot(g.u_clamp, g.i_clamp, g.antiwindup, e, z, -g.p * e - g.d * r - g.i * z)
        for i in range(2):
            u, uu = pid_law(g, e[i], r[i], z[i])
            zd = integral_rate(g, e[i], z[i], uu)
            assert Ul[i] == u == uv[i]
            assert out[2 * nq + i] == zd == zv[i]
            branches.add((abs(uu) > g.u_clamp, zd == 0.0))
            assert D[i, 0] == (0.0 if abs(uu) > g.u_clamp else -g.p)
    assert len(branches) == 4  # saturated or not × integrating or blocked


def test_one_vocabulary_from_the_scene_to_the_law():
    """PidGains' fields are the law's argument names and the scene's pid: keys; the
    old scene keys (kp, kd, ki, u_max, i_max, anti_windup) are read with a warning
    naming the new key, and an old and a new name of one field are refused."""
    import inspect
    import warnings

    from soft_gripper.core.params import PID_RENAMED, pid_gains_from_mapping
    from soft_gripper.core.scene import SceneError, scene_from_dict

    fields = [f.name for f in dataclasses.fields(PidGains)]
    assert fields == ["p", "i", "d", "i_clamp", "u_clamp", "antiwindup"]
    law = (
        list(inspect.signature(pidmod.pid_output).parameters)[:4]
        + list(inspect.signature(pidmod.pid_zdot).parameters)[:3]
    )
    assert set(law) == set(fields)
    assert set(PID_RENAMED.values()) == set(fields)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        new = scene_from_dict({"pid": {"p": 600.0, "d": 20.0, "antiwindup": True}}).pid
    with pytest.warns(FutureWarning) as said:
        old = pid_gains_from_mapping(
            {"kp": 600.0, "kd": 20.0, "anti_windup": True}, source="my.yaml"
        )
    assert [str(w.message).split(" (")[0] for w in said] == [
        "my.yaml: pid.kp is now pid.p",
        "my.yaml: pid.kd is now pid.d",
        "my.yaml: pid.anti_windup is now pid.antiwindup",
    ]
    assert all(str(w.message).endswith("rename it") for w in said)
    assert old == new == PidGains(p=600.0, d=20.0, antiwindup=True)
    with pytest.raises(SceneError, match=r"pid\.kp .*given twice, as kp and as p"):
        scene_from_dict({"pid": {"kp": 1.0, "p": 2.0}})
