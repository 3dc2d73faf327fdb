"""The analytic Jacobian of the pinch right-hand side (issue 4, item 1).

Checked against central finite differences of the *reference* right-hand
side :meth:`PinchSystem.rhs` for every effect combination, and the
generated/compiled right-hand sides against the reference.

Tolerances: the central difference with step ``h_j = 1e-6 · max(|y_j|, 1e-3)``
has truncation error ~h² |f'''| and rounding error ~eps |f| / h; with entries
of the rows spanning ~1e-2 … 1e10 (stiff rows: α² = 4e8 times O(10) geometric
factors), both stay below ~1e-7 of a row's largest entry (measured: ≤ 3e-8).
We ask for 2e-6 of the row's max-norm: four decades below any real error
(a missing term is O(1) of its entry, and no entry that matters is below
1e-5 of its row's largest).  The right-hand sides agree to rounding: the
generated code sums the same terms in another order, ~1e-15 relative; we
ask for 1e-12.
"""

from __future__ import annotations

import numpy as np
import pytest
from deps import require
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from soft_gripper.core import fast
from soft_gripper.core.dynamics import Inputs, PinchSystem
from soft_gripper.core.params import Effects, PidGains

FD_TOL = 2e-6
RHS_TOL = 1e-12

EFFECTS = {
    "default": Effects(),
    "no_tangential": Effects(tangential_deformation=False),
    "radial": Effects(fingertip_model="radial"),
    "as_printed": Effects(tangential_coupling="as_printed"),
    "position_rolling": Effects(rolling_stabilisation="position"),
    "torque_no_gravity_no_visc": Effects(controller="none", gravity=False, viscosity=False),
    "torque_external_force": Effects(controller="none", external_force=True),
    "prescribed_external_force": Effects(
        finger_dynamics=False, controller="none", external_force=True
    ),
    "prescribed_no_tangential": Effects(
        finger_dynamics=False, controller="none", tangential_deformation=False
    ),
    "prescribed_radial_position": Effects(
        finger_dynamics=False,
        controller="none",
        fingertip_model="radial",
        rolling_stabilisation="position",
    ),
    "radial_torque_no_visc": Effects(controller="none", fingertip_model="radial", viscosity=False),
}


def _joint_motion(t):
    return (0.05 + 0.1 * t, 0.03 - 0.05 * t, 0.1, -0.05, 1.0, 2.0)


def _inputs():
    return Inputs(
        theta_d=np.array([0.1, 0.02]),
        torque=np.array([0.3, -0.2]),
        force=np.array([-2.0, 0.5]),
        force_point=np.array([0.0, 0.03]),
        joint_motion=_joint_motion,
    )


def _state(system, q9, qd9, z):
    return system.state_from_full(q9, qd9, z)


def _fd_jacobian(system, t, y, inputs):
    n = y.size
    J = np.empty((n, n))
    for j in range(n):
        h = 1e-6 * max(abs(y[j]), 1e-3)
        yp, ym = y.copy(), y.copy()
        yp[j] += h
        ym[j] -= h
        J[:, j] = (system.rhs(t, yp, inputs) - system.rhs(t, ym, inputs)) / (2 * h)
    return J


def _row_rel_error(J, Jref):
    scale = np.abs(Jref).max(axis=1, keepdims=True)
    scale[scale == 0] = 1.0
    return float((np.abs(J - Jref) / scale).max())


# a grasp in contact, away from the max(d, 0) kink and the cap-edge limit
Q9 = np.array([0.001, 0.0762, 0.02, 0.05, 0.03, 0.002, 0.0015, 0.0003, -0.0002])
QD9 = np.array([0.01, -0.02, 0.3, -0.4, 0.2, 0.003, -0.002, 0.001, 0.004])


@pytest.mark.parametrize("name", sorted(EFFECTS))
def test_jacobian_matches_central_differences(name):
    system = PinchSystem(effects=EFFECTS[name], kappa=(1e-4, -2e-4))
    inputs = _inputs()
    y = _state(system, Q9, QD9, [0.01, -0.02])
    J = system.jacobian(0.1, y, inputs, compiled=False)
    assert J.shape == (system.ny, system.ny)
    assert _row_rel_error(J, _fd_jacobian(system, 0.1, y, inputs)) < FD_TOL
    # the generated right-hand side is the reference one
    f_ref = system.rhs(0.1, y, inputs)
    f_gen = fast.python_rhs(system, 0.1, y, inputs)
    assert np.abs(f_gen - f_ref).max() <= RHS_TOL * np.abs(f_ref).max()


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.sampled_from(
        ["default", "no_tangential", "prescribed_external_force", "radial_torque_no_visc"]
    ),
    st.lists(st.floats(-1.0, 1.0), min_size=9, max_size=9),
    st.lists(st.floats(-1.0, 1.0), min_size=9, max_size=9),
    st.floats(0.2, 3.0),
    st.floats(0.2, 3.0),
)
def test_jacobian_over_states(name, u, v, d1, d2):
    """Random grasps: pose ±2 mm / ±0.2 rad, joints ±0.3 rad, dn 0.2–3 mm."""
    system = PinchSystem(effects=EFFECTS[name], kappa=(1e-4, -2e-4))
    inputs = _inputs()
    u, v = np.array(u), np.array(v)
    q9 = np.array(
        [
            2e-3 * u[0],
            0.0762 + 2e-3 * u[1],
            0.2 * u[2],
            0.3 * u[3],
            0.3 * u[4],
            1e-3 * d1,
            1e-3 * d2,
            5e-4 * u[7],
            5e-4 * u[8],
        ]
    )
    qd9 = np.array([0.05, 0.05, 1.0, 1.0, 1.0, 0.01, 0.01, 0.01, 0.01]) * v
    y = _state(system, q9, qd9, [0.01 * u[5], 0.01 * u[6]])
    J = system.jacobian(0.0, y, inputs, compiled=False)
    assert _row_rel_error(J, _fd_jacobian(system, 0.0, y, inputs)) < FD_TOL


def test_saturated_pid_has_no_torque_derivative():
    """Saturated output: torque columns vanish; the integral still follows the error."""
    system = PinchSystem(effects=Effects(), gains=PidGains(u_clamp=0.01), kappa=(0.0, 0.0))
    inputs = _inputs()
    y = _state(system, Q9, QD9, [0.01, -0.02])
    J = system.jacobian(0.0, y, inputs, compiled=False)
    assert _row_rel_error(J, _fd_jacobian(system, 0.0, y, inputs)) < FD_TOL
    nq = system.nq
    assert np.all(J[nq : 2 * nq, 2 * nq :] == 0.0)
    assert J[2 * nq, 3] == 1.0 and J[2 * nq + 1, 4] == 1.0


@pytest.mark.parametrize("name", ["default", "prescribed_no_tangential"])
def test_compiled_path_agrees_with_reference(name):
    """numba path == reference (first run compiles, ~30 s; cached afterwards)."""
    require("numba")
    system = PinchSystem(effects=EFFECTS[name], kappa=(1e-4, -2e-4))
    inputs = _inputs()
    y = _state(system, Q9, QD9, [0.01, -0.02])
    fp = fast.FastPinch(system)
    f_ref = system.rhs(0.1, y, inputs)
    assert np.abs(fp.rhs(0.1, y, inputs) - f_ref).max() <= RHS_TOL * np.abs(f_ref).max()
    J_py = system.jacobian(0.1, y, inputs, compiled=False)
    J_c = system.jacobian(0.1, y, inputs, compiled=True)
    assert np.abs(J_c - J_py).max() <= RHS_TOL * np.abs(J_py).max()


def test_jacobian_spectrum_is_stiff():
    """The fastest eigenvalues sit near −α, −β, −K_D/I_f ≈ −1e5 s⁻¹ (docs/model.md §5).

    (At the undeformed initial contact the object is not yet supported, so a
    slow unstable eigenvalue (+44 s⁻¹, falling under gravity) is physical.)
    """
    system = PinchSystem(kappa=(0.0, 0.0))
    y = system.state_from_full([0, 0.0762, 0, 0, 0, 0, 0, 0, 0])
    ev = np.linalg.eigvals(system.jacobian(0.0, y, _inputs(), compiled=False))
    assert 5e4 < np.abs(ev.real).max() < 5e5


def test_open_contact_with_tangential_deformation_has_no_force_in_every_path():
    """U vanishes identically for dn < 0, so neither the reference rhs, the generated code
    nor the compiled kernels may keep the d_t^2 part of dU/dd (a past bug in all three)."""
    from soft_gripper.core import fast
    from soft_gripper.core.dynamics import Inputs, PinchSystem

    sysm = PinchSystem()
    q9 = [0.0, 0.0762, 0.0, 0.0, 0.0, -1e-4, 0.002, 0.003, 0.0005]  # right tip open, dt1 != 0
    y = sysm.state_from_full(q9)
    inp = Inputs()
    ev = sysm.evaluate(0.0, y, inp)
    assert ev.lam[0] == 0.0 and ev.lam[2] == 0.0
    ref = sysm.rhs(0.0, y, inp)
    np.testing.assert_allclose(fast.python_rhs(sysm, 0.0, y, inp), ref, rtol=1e-12, atol=1e-9)
    if fast.HAVE_NUMBA:
        np.testing.assert_allclose(fast.fast_for(sysm).rhs(0.0, y, inp), ref, rtol=1e-12, atol=1e-9)
