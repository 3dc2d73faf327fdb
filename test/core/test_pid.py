"""The one PID law (docs/model.md M15): closed forms, limits, anti-windup, validation."""
import math

import numpy as np
import pytest
from hypothesis import given, strategies as st

from soft_gripper.core.params import ParameterError, PidGains
from soft_gripper.core.pid import Pid, integral_rate, pid_law

PAPER = PidGains()


def test_paper_gains_are_the_defaults():
    assert (PAPER.kp, PAPER.kd, PAPER.ki) == (300.0, 14.0, 0.1)


@given(e=st.floats(-1, 1), r=st.floats(-10, 10), z=st.floats(-1, 1))
def test_law_is_the_papers(e, r, z):
    u, u_unsat = pid_law(PAPER, e, r, z)
    assert u == u_unsat == pytest.approx(-300 * e - 14 * r - 0.1 * z, rel=1e-15, abs=1e-15)


def test_derivative_acts_on_the_measurement_so_a_setpoint_step_gives_no_kick():
    pid = Pid(PAPER)
    u0 = pid.step(np.array([0.0, 0.0]), np.zeros(2), 1e-3)
    u1 = pid.step(np.array([-0.1, -0.1]), np.zeros(2), 1e-3)     # set-point jumps by 0.1 rad
    # only the proportional (+ tiny integral) part reacts: 30 N m, not kd * 0.1/dt = 1400 N m
    np.testing.assert_allclose(u1 - u0, 30.0 + 0.1 * 0.1 * 1e-3, rtol=1e-12)


def test_discrete_integral_and_reset():
    pid = Pid(PidGains(kp=0, kd=0, ki=2.0))
    for _ in range(10):
        u = pid.step([0.5, -0.5], [0, 0], 0.01)
    np.testing.assert_allclose(pid.integral, [0.05, -0.05], rtol=1e-14)
    np.testing.assert_allclose(u, [-0.1, 0.1], rtol=1e-14)
    pid.reset()
    np.testing.assert_array_equal(pid.integral, [0, 0])


def test_saturation_clamp_and_anti_windup():
    g = PidGains(kp=100, kd=0, ki=10, u_max=5.0, anti_windup=True)
    pid = Pid(g)
    for _ in range(100):
        u = pid.step([-1.0, 1.0], [0, 0], 0.01)
    np.testing.assert_array_equal(u, [5.0, -5.0])
    # saturated in the error's direction from the first sample: the integral never winds up
    np.testing.assert_array_equal(pid.integral, [0.0, 0.0])
    no_aw = Pid(PidGains(kp=100, kd=0, ki=10, u_max=5.0, i_max=0.3))
    for _ in range(100):
        no_aw.step([-1.0, 1.0], [0, 0], 0.01)
    np.testing.assert_allclose(no_aw.integral, [-0.3, 0.3])      # held by the clamp
    assert integral_rate(g, -1.0, 0.0, u_unsat=6.0) == 0.0
    assert integral_rate(g, 1.0, 0.0, u_unsat=6.0) == 1.0        # unwinding is allowed


@pytest.mark.parametrize("kw,key", [
    (dict(kp=-1.0), "pid.kp"), (dict(kd=math.nan), "pid.kd"), (dict(ki=math.inf), "pid.ki"),
    (dict(u_max=0.0), "pid.u_max"), (dict(i_max=-1.0), "pid.i_max"),
    (dict(anti_windup="yes"), "pid.anti_windup")])
def test_invalid_gains_are_refused_by_name(kw, key):
    with pytest.raises(ParameterError) as ei:
        PidGains(**kw)
    assert ei.value.key == key and key in str(ei.value)


def test_gain_update_is_validated_and_keeps_the_old_gains_on_error():
    pid = Pid(PAPER)
    with pytest.raises(ValueError):
        pid.set_gains([PAPER])                   # one set for two joints: refused
    assert pid.gains == (PAPER, PAPER)
    new = PidGains(kp=100.0)
    pid.set_gains([new, PAPER])
    assert pid.gains[0].kp == 100.0
    with pytest.raises(ValueError, match="dt_s"):
        pid.step([0, 0], [0, 0], 0.0)


def test_compiled_and_batched_pid_are_the_one_law():
    """The kernels' pid_torques (per state and batched) agree with pid_law/integral_rate.

    Random errors, rates and integrals around saturation (u_max = 2 N·m,
    i_max = 0.01 rad·s, anti-windup on) so that every branch is taken.
    """
    from soft_gripper.core import fast, pid as pidmod
    g = PidGains(kp=300.0, kd=14.0, ki=50.0, u_max=2.0, i_max=0.01, anti_windup=True)
    rng = np.random.default_rng(11)
    k = fast.kernels()
    nq = 9
    G = np.array([1.0, g.kp, g.kd, g.ki, g.u_max, g.i_max, 1.0, 0.05, -0.02])
    branches = set()
    for _ in range(400):
        y = np.zeros(2 * nq + 2)
        y[3:5] = G[7:9] + rng.normal(0, 0.01, 2)
        y[nq + 3:nq + 5] = rng.normal(0, 0.1, 2)
        y[2 * nq:] = rng.choice([-0.01, 0.0, 0.005, 0.01], 2)
        Ul, out, D = np.zeros(12), np.zeros(2 * nq + 2), np.zeros((2, 4))
        k.pid_torques(y, nq, G, Ul, out, D)
        e, r, z = y[3:5] - G[7:9], y[nq + 3:nq + 5], y[2 * nq:]
        uv = np.empty((1, 2))
        k.pid_torques_batch(y[None, :], nq, G, np.zeros(12), uv)
        uv = uv[0]
        zv = pidmod.pid_zdot(g.u_max, g.i_max, g.anti_windup, e, z, -g.kp * e - g.kd * r - g.ki * z)
        for i in range(2):
            u, uu = pid_law(g, e[i], r[i], z[i])
            zd = integral_rate(g, e[i], z[i], uu)
            assert Ul[i] == u == uv[i]
            assert out[2 * nq + i] == zd == zv[i]
            branches.add((abs(uu) > g.u_max, zd == 0.0))
            assert D[i, 0] == (0.0 if abs(uu) > g.u_max else -g.kp)
    assert len(branches) == 4          # saturated or not × integrating or blocked
