"""Joint friction of the fingers (docs/model.md M10′; issue 20).

The friction is a torque on each dynamic joint, ``-b w - tau_c tanh(w / v_eps)``:
checked against the same system driven by the hand-computed torque (the
formula written here from the docs, not from the law's source), its analytic
Jacobian against central differences (at rates where the tanh's slope
matters), the compiled kernels against the reference, and zero friction
against the paper's model bit for bit.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from deps import require
from test_jacobian import FD_TOL, RHS_TOL, _fd_jacobian, _row_rel_error  # its error budget

from soft_gripper.core import fast
from soft_gripper.core.dynamics import Inputs, PinchSystem
from soft_gripper.core.params import Effects, GripperParams, ParameterError
from soft_gripper.core.scene import scene_from_dict

#: friction large enough to matter next to the fingertip torques, v_eps comparable to
#: the rates below so that the Coulomb term's slope is in the Jacobian
FRICTION = dict(b_joint=0.08, tau_c=0.05, v_eps=0.5)
Q9 = np.array([0.001, 0.0762, 0.02, 0.05, 0.03, 0.002, 0.0015, 0.0003, -0.0002])
QD9 = np.array([0.01, -0.02, 0.3, -0.4, 0.2, 0.003, -0.002, 0.001, 0.004])
EFFECTS = {
    "pid": Effects(),
    "pid_no_tangential": Effects(tangential_deformation=False),
    "torque": Effects(controller="none"),
    "torque_radial": Effects(controller="none", fingertip_model="radial"),
}


def _inputs():
    return Inputs(
        theta_d=np.array([0.1, 0.02]),
        torque=np.array([0.3, -0.2]),
        joint_motion=lambda t: (0.05 + 0.1 * t, 0.03 - 0.05 * t, 0.1, -0.05, 1.0, 2.0),
    )


def _system(effects, **friction):
    return PinchSystem(GripperParams(**friction), effects, kappa=(1e-4, -2e-4))


def test_friction_is_the_hand_computed_torque_on_each_joint():
    """Held torques u with friction = u + τ_f(θ̇) without, τ_f written here from M10′."""
    b, tc, ve = FRICTION["b_joint"], FRICTION["tau_c"], FRICTION["v_eps"]
    eff = EFFECTS["torque"]
    with_f, without = _system(eff, **FRICTION), _system(eff)
    inp = _inputs()
    y = with_f.state_from_full(Q9, QD9)
    tau_f = [-b * w - tc * math.tanh(w / ve) for w in (QD9[3], QD9[4])]
    shifted = dataclasses.replace(inp, torque=inp.torque + np.array(tau_f))
    ref = without.rhs(0.1, y, shifted)
    got = with_f.rhs(0.1, y, inp)
    assert np.abs(got - ref).max() <= RHS_TOL * np.abs(ref).max()
    # and it changes the joints' accelerations by τ_f / I_f, to first order
    free = without.rhs(0.1, y, inp)
    assert abs(got[12] - free[12]) > 0.1 * abs(tau_f[0]) / with_f.params.I_f
    gen = fast.python_rhs(with_f, 0.1, y, inp)
    assert np.abs(gen - ref).max() <= RHS_TOL * np.abs(ref).max()


@pytest.mark.parametrize("name", sorted(EFFECTS))
@pytest.mark.parametrize("rates", [(0.3, -0.4), (0.02, -0.7), (0.0, 1e-3)])
def test_jacobian_with_friction_matches_central_differences(name, rates):
    system = _system(EFFECTS[name], **FRICTION)
    inputs = _inputs()
    qd9 = QD9.copy()
    qd9[3], qd9[4] = rates
    y = system.state_from_full(Q9, qd9, [0.01, -0.02])
    J = system.jacobian(0.1, y, inputs, compiled=False)
    assert _row_rel_error(J, _fd_jacobian(system, 0.1, y, inputs)) < FD_TOL
    f_ref = system.rhs(0.1, y, inputs)
    f_gen = fast.python_rhs(system, 0.1, y, inputs)
    assert np.abs(f_gen - f_ref).max() <= RHS_TOL * np.abs(f_ref).max()


@pytest.mark.parametrize("name", ["pid", "torque_radial"])
def test_compiled_kernels_with_friction_agree_with_the_reference(name):
    require("numba")
    system = _system(EFFECTS[name], **FRICTION)
    inputs = _inputs()
    qd9 = QD9.copy()
    qd9[3] = 0.2  # |w| < v_eps: the tanh's slope is in the Jacobian
    y = system.state_from_full(Q9, qd9, [0.01, -0.02])
    fp = fast.FastPinch(system)
    f_ref = system.rhs(0.1, y, inputs)
    assert np.abs(fp.rhs(0.1, y, inputs) - f_ref).max() <= RHS_TOL * np.abs(f_ref).max()
    J_py = system.jacobian(0.1, y, inputs, compiled=False)
    J_c = fp.jacobian(0.1, y, inputs)
    assert np.abs(J_c - J_py).max() <= RHS_TOL * np.abs(J_py).max()
    assert _row_rel_error(J_c, _fd_jacobian(system, 0.1, y, inputs)) < FD_TOL


def test_zero_friction_is_the_paper_model_bit_for_bit_and_prescribed_joints_ignore_it():
    inputs = _inputs()
    for eff in EFFECTS.values():
        a, b = _system(eff), PinchSystem(GripperParams(), eff, kappa=(1e-4, -2e-4))
        y = a.state_from_full(Q9, QD9, [0.01, -0.02])
        assert np.array_equal(a.rhs(0.1, y, inputs), b.rhs(0.1, y, inputs))
        assert not fast.pid_vector(a, inputs)[9:11].any()
    pre = Effects(finger_dynamics=False, controller="none")
    a, b = _system(pre, **FRICTION), _system(pre)
    y = a.state_from_full(Q9, QD9)
    assert np.array_equal(a.rhs(0.1, y, inputs), b.rhs(0.1, y, inputs))
    assert not fast.pid_vector(a, inputs)[9:11].any()


def test_friction_parameters_are_validated_and_read_from_a_scene():
    with pytest.raises(ParameterError, match="gripper.b_joint"):
        GripperParams(b_joint=-0.1)
    with pytest.raises(ParameterError, match="gripper.tau_c"):
        GripperParams(tau_c=-1e-3)
    with pytest.raises(ParameterError, match="gripper.v_eps"):
        GripperParams(v_eps=0.0)
    scene = scene_from_dict({"gripper": {"b_joint": 0.02, "tau_c": 0.01}})
    assert scene.gripper.b_joint == 0.02 and scene.gripper.tau_c == 0.01
    assert scene.gripper.v_eps == 0.01 and scene.gripper.has_joint_friction


def test_released_fingers_feel_the_same_friction():
    # after a grasp loss the fingers carry no load: I_f θ̈ = u + τ_f(θ̇), τ_f by hand
    from soft_gripper.core.release import ReleasedRun

    b, tc, ve = FRICTION["b_joint"], FRICTION["tau_c"], FRICTION["v_eps"]
    system = _system(EFFECTS["torque"], **FRICTION)
    run = ReleasedRun(system, 0.0, Q9, QD9, (0.0, 0.0), 0.0)
    inp = _inputs()
    x = np.array([0.05, 0.03, 0.2, -0.6, 0.0, 0.0])
    got = run.finger_rhs(0.0, x, inp)
    want = [(inp.torque[i] - b * w - tc * math.tanh(w / ve)) / 125e-6 for i, w in enumerate(x[2:4])]
    np.testing.assert_allclose(got[2:4], want, rtol=1e-12)


def test_the_simulated_hardware_with_friction_drops_the_object_and_its_fingers_go_on():
    # gripper_sim's core: after the release the fingers' held-torque steps feel the friction
    from test_release import _held_hardware

    from soft_gripper.core.hardware import SimulatedGripper, sampled_loop
    from soft_gripper.core.pid import Pid

    sc = _held_hardware().scene
    sc = dataclasses.replace(sc, gripper=dataclasses.replace(sc.gripper, b_joint=0.05, tau_c=0.02))
    sim = SimulatedGripper(sc, on_grasp_loss="release")
    refs = [(0.0, np.radians([6.0, 6.0])), (0.1, np.radians([-5.0, -5.0]))]
    t, q, pose, fault = sampled_loop(sim, Pid(sc.pid), refs, 1.0)
    assert fault is None and sim.released
    np.testing.assert_allclose(q[-1], np.radians([-5.0, -5.0]), atol=1e-4)


def test_the_held_torque_step_with_viscous_friction_is_the_closed_form():
    # I θ̈ = τ − b θ̇: θ̇ → τ/b exponentially with time constant I/b (closed form)
    from soft_gripper.core.release import constant_torque_step, held_torque_step

    p = GripperParams(b_joint=0.02)
    th0, w0, tau, dt = np.array([0.1, -0.2]), np.array([0.5, -1.0]), np.array([0.3, 0.01]), 0.004
    th, w = held_torque_step(th0, w0, tau, dt, p)
    w_inf, k = tau / p.b_joint, p.b_joint / p.I_f
    e = math.exp(-k * dt)
    np.testing.assert_allclose(w, w_inf + (w0 - w_inf) * e, rtol=1e-8)
    np.testing.assert_allclose(th, th0 + w_inf * dt + (w0 - w_inf) * (1 - e) / k, rtol=1e-8)
    # without friction it is the exact constant-torque step
    got = held_torque_step(th0, w0, tau, dt, GripperParams())
    want = constant_torque_step(th0, w0, tau, dt, GripperParams().I_f)
    assert all(np.array_equal(a, b) for a, b in zip(got, want))
