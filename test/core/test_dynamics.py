"""The assembled dynamics: structure, effects, energy (M11-M13)."""

import dataclasses

import numpy as np
import pytest

from soft_gripper.core.dynamics import Inputs, PinchSystem, augmented_system
from soft_gripper.core.params import Effects, GripperParams
from soft_gripper.core.scene import Scene

P = GripperParams()
RNG = np.random.default_rng(7)

ALL_EFFECTS = [
    Effects(),
    Effects(tangential_deformation=False),
    Effects(fingertip_model="radial"),
    Effects(finger_dynamics=False, controller="none"),
    Effects(finger_dynamics=False, controller="none", tangential_deformation=False),
    Effects(controller="none", viscosity=False, gravity=False),
    Effects(tangential_coupling="as_printed", rolling_stabilisation="position"),
    Effects(external_force=True),
]


def grasp_state(system, rng, scale=1.0):
    """A perturbed state near a 6 deg grasp, with random velocities."""
    q9 = np.array([0.0, 0.073, 0.0, 0.1, 0.1, 0.008, 0.008, 0.0005, 0.0005])
    q9 += scale * rng.normal(0, [1e-3, 1e-3, 0.02, 0.02, 0.02, 5e-4, 5e-4, 2e-4, 2e-4])
    qd9 = scale * rng.normal(0, [0.05, 0.05, 0.5, 0.5, 0.5, 0.01, 0.01, 0.01, 0.01])
    return system.state_from_full(q9, qd9, z=rng.normal(0, 0.01, 2))


def inputs_for(eff):
    inp = Inputs(
        theta_d=np.radians([6.0, 8.0]),
        torque=np.array([0.2, -0.1]),
        force=np.array([-1.0, 0.5]),
        force_point=np.array([0.0, 0.03]),
    )
    if not eff.finger_dynamics:
        inp.joint_motion = lambda t: (0.1 + 0.01 * t, 0.12, 0.01, 0.0, 0.3, -0.2)
    return inp


@pytest.mark.parametrize(
    "eff",
    ALL_EFFECTS,
    ids=lambda e: (
        f"{e.fingertip_model}-dt{e.has_dt}-"
        f"fd{e.finger_dynamics}-{e.controller}-{e.rolling_stabilisation}"
    ),
)
def test_structured_solve_equals_dense_augmented_solve(eff):
    fast, ref = PinchSystem(P, eff), PinchSystem(P, eff, solver="augmented")
    inp = inputs_for(eff)
    for _ in range(5):
        y = grasp_state(fast, RNG)
        a, b = fast.evaluate(0.1, y, inp), ref.evaluate(0.1, y, inp)
        # the dense 13x13 system has condition ~1.5e4 (M13): agreement to ~1e-10 relative
        np.testing.assert_allclose(a.ydot, b.ydot, rtol=1e-9, atol=1e-9 * np.abs(b.ydot).max())
        np.testing.assert_allclose(a.lam, b.lam, rtol=1e-9, atol=1e-9)


def test_augmented_matrix_is_regular_with_the_stated_determinant():
    sysm = PinchSystem(P, Effects())
    y = grasp_state(sysm, RNG)
    ev = sysm.evaluate(0.0, y, Inputs())
    from soft_gripper.core.kinematics import constraints

    _, Phi, _, _ = constraints(P, ev.q, ev.qd)
    A, _ = augmented_system(sysm.M_diag, Phi, np.zeros(9), np.zeros(4))
    # docs/model.md M13: det = I_f^2 I_obj m^2 (up to sign)
    assert abs(np.linalg.det(A)) == pytest.approx(P.I_f**2 * P.I_obj * P.m**2, rel=1e-8)


@pytest.mark.parametrize(
    "eff,nq,nz",
    [
        (Effects(), 9, 2),
        (Effects(tangential_deformation=False), 7, 2),
        (Effects(fingertip_model="radial"), 7, 2),
        (Effects(finger_dynamics=False, controller="none"), 7, 0),
        (Effects(finger_dynamics=False, controller="none", tangential_deformation=False), 5, 0),
        (Effects(controller="none"), 9, 0),
    ],
)
def test_switched_off_effects_are_not_in_the_state(eff, nq, nz):
    s = PinchSystem(P, eff)
    assert (s.nq, s.nz, s.ny) == (nq, nz, 2 * nq + nz)
    if not eff.has_dt:
        assert "dt1" not in s.coordinate_names
    if not eff.finger_dynamics:
        assert "theta1" not in s.coordinate_names


@pytest.mark.parametrize(
    "off,zeroed",
    [
        ("gravity", dict(g=0.0)),
        ("viscosity", dict(c_n=0.0, c_t=0.0)),
    ],
)
def test_effect_off_equals_full_model_with_the_effect_zero(off, zeroed):
    full = PinchSystem(dataclasses.replace(P, **zeroed), Effects())
    cut = PinchSystem(P, dataclasses.replace(Effects(), **{off: False}))
    inp = Inputs(theta_d=np.radians([6.0, 6.0]))
    for _ in range(3):
        y = grasp_state(full, RNG)
        np.testing.assert_allclose(cut.rhs(0, y, inp), full.rhs(0, y, inp), rtol=1e-13, atol=1e-9)


def test_external_force_off_equals_zero_force():
    on = PinchSystem(P, Effects(external_force=True))
    off = PinchSystem(P, Effects())
    inp = Inputs(force=np.zeros(2), force_point=np.array([0.01, 0.02]))
    y = grasp_state(on, RNG)
    np.testing.assert_array_equal(on.rhs(0, y, inp), off.rhs(0, y, inp))


def test_prescribed_fingers_reproduce_the_dynamic_fingers_trajectory():
    """Prescribing exactly the joint motion of a dynamic run gives the same object motion."""
    from scipy.integrate import solve_ivp

    sc = Scene()
    dyn = PinchSystem(sc.gripper, sc.effects, sc.pid, sc.kappa())
    inp_d = Inputs(theta_d=np.radians([6.0, 6.0]))
    tol = dict(method="Radau", rtol=1e-8, atol=1e-11)
    sol_d = solve_ivp(
        lambda t, y: dyn.rhs(t, y, inp_d),
        (0, 0.3),
        dyn.state_from_full(sc.initial_q()),
        dense_output=True,
        **tol,
    )
    i1, nq = dyn.index("theta1"), dyn.nq

    def motion(t):  # joint angles, rates and accelerations of the dynamic run, exactly
        y = sol_d.sol(t)
        acc = dyn.rhs(t, y, inp_d)[nq + i1 : nq + i1 + 2]
        return y[i1], y[i1 + 1], y[nq + i1], y[nq + i1 + 1], acc[0], acc[1]

    eff = dataclasses.replace(sc.effects, finger_dynamics=False, controller="none")
    pres = PinchSystem(sc.gripper, eff, kappa=sc.kappa())
    inp = Inputs(joint_motion=motion)
    sol_p = solve_ivp(
        lambda t, y: pres.rhs(t, y, inp), (0, 0.3), pres.state_from_full(sc.initial_q()), **tol
    )
    # both runs at rtol 1e-8 on a 0.07 m pose: agreement to ~1e-9; the dense output used as
    # the prescription is itself accurate only to ~rtol, hence 1e-7
    np.testing.assert_allclose(sol_p.y[:3, -1], sol_d.y[:3, -1], atol=1e-7)
    assert pres.ny == dyn.ny - 6  # no theta1, theta2, their rates, PID integrals


def _energy_run(viscosity):
    """Joints locked at 0.1 rad (prescribed, so no work is put in), the object released
    0.3 mm and 0.6 deg away from its equilibrium: it oscillates in the grasp."""
    from scipy.integrate import solve_ivp

    from soft_gripper.core.equilibrium import solve_equilibrium
    from soft_gripper.core.kinematics import constraints

    eff = Effects(finger_dynamics=False, controller="none", viscosity=viscosity)
    sysm = PinchSystem(P, eff)
    eq = solve_equilibrium(0.1, 0.1)
    q9 = np.array([eq.x, eq.y + 3e-4, eq.theta + 0.01, 0.1, 0.1, 0, 0, 0, 0])
    c, _, _, _ = constraints(P, q9, [0] * 9)
    q9[5:] = [-c[0], -c[1], -c[2], -c[3]]  # deformations consistent with (M3), (M4')
    y0 = sysm.state_from_full(q9, np.zeros(9))
    inp = Inputs(joint_motion=lambda t: (0.1, 0.1, 0.0, 0.0, 0.0, 0.0))
    sol = solve_ivp(
        lambda t, y: sysm.rhs(t, y, inp),
        (0, 0.05),
        y0,
        method="Radau",
        rtol=1e-10,
        atol=1e-13,
        dense_output=True,
    )
    ts = np.linspace(0, 0.05, 201)
    Y = sol.sol(ts)
    assert Y[sysm.index("dn1")].min() > 1e-3 and Y[sysm.index("dn2")].min() > 1e-3
    E = np.array([sum(sysm.energy(t, Y[:, k], inp)) for k, t in enumerate(ts)])
    return E, sysm, sol


def test_energy_is_conserved_without_viscosity_and_control():
    E, _, _ = _energy_run(viscosity=False)
    # with exactly satisfied constraints T + U is invariant; the Baumgarte terms keep the
    # residuals at the integrator's tolerance (~1e-12 m) against constraint forces of
    # ~50 N, so T + U may move by ~1e-10 J; the oscillation exchanges ~1e-3 J.
    swing = np.ptp(E)
    assert swing < 1e-10, swing


def test_energy_never_increases_with_viscosity():
    E, _, _ = _energy_run(viscosity=True)
    assert E[-1] < E[0] - 1e-5  # it really dissipates
    assert np.all(np.diff(E) <= 1e-9)  # and never gains more than the integration noise
