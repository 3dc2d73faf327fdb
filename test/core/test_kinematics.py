"""Constraint Jacobians and convective terms against finite differences (M1-M4')."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from soft_gripper.core.kinematics import (
    COORDINATE_NAMES,
    Geometry,
    constraints,
    coordinates,
    fingertip_centres,
    pose_hessians,
)
from soft_gripper.core.params import GripperParams

P = GripperParams()


def test_undeformed_fingertips_touch_the_object_at_zero_angles():
    # docs/model.md M3: W_fi - d_fi = W_obj/2 + a, so C^H = 0 with dn = 0 at the Fig. 9(a) state
    q = [0, P.L, 0, 0, 0, 0, 0, 0, 0]
    C, _, _, _ = constraints(P, q, [0] * 9)
    np.testing.assert_allclose(C, 0.0, atol=1e-17)


def test_coordinates_put_each_part_under_its_name():
    # by COORDINATE_NAMES (docs/model.md §1), not by the index constants coordinates() uses
    q = coordinates((1.0, 2.0, 3.0), (4.0, 5.0), (6.0, 7.0), (8.0, 9.0))
    assert q.shape == (9,)
    assert dict(zip(COORDINATE_NAMES, q)) == {
        'x': 1.0,
        'y': 2.0,
        'theta': 3.0,
        'theta1': 4.0,
        'theta2': 5.0,
        'dn1': 6.0,
        'dn2': 7.0,
        'dt1': 8.0,
        'dt2': 9.0,
    }
    assert list(coordinates((1.0, 2.0, 3.0), (4.0, 5.0))[5:]) == [0.0] * 4


def test_fingertip_centres_are_mirror_images():
    # M1 corrected: O2 uses theta2; equal angles give mirrored centres
    o1x, o1y, o2x, o2y = fingertip_centres(P, 0.3, 0.3)
    assert o2x == pytest.approx(-o1x, abs=1e-17) and o2y == pytest.approx(o1y, abs=1e-17)
    o1x, o1y, o2x, o2y = fingertip_centres(P, 0.3, -0.2)
    assert o2y == pytest.approx(P.L * math.cos(-0.2) - P.d_fi * math.sin(-0.2))


states = st.tuples(
    st.floats(-0.02, 0.02),
    st.floats(0.06, 0.08),
    st.floats(-0.4, 0.4),
    st.floats(-0.4, 0.4),
    st.floats(-0.4, 0.4),
    st.floats(0, 0.008),
    st.floats(0, 0.008),
    st.floats(-0.003, 0.003),
    st.floats(-0.003, 0.003),
)
velocities = st.lists(st.floats(-2, 2), min_size=9, max_size=9)


@settings(max_examples=60, deadline=None)
@given(q=states, qd=velocities, kappa=st.tuples(st.floats(-1e-3, 1e-3), st.floats(-1e-3, 1e-3)))
def test_jacobian_and_convective_terms_match_finite_differences(q, qd, kappa):
    q, qd = np.array(q), np.array(qd)
    C, Phi, gamma, _ = constraints(P, q, qd, kappa)
    h = 1e-6
    Phi_fd = np.zeros((4, 9))
    for j in range(9):
        e = np.zeros(9)
        e[j] = h
        Phi_fd[:, j] = (
            np.array(constraints(P, q + e, qd, kappa)[0])
            - np.array(constraints(P, q - e, qd, kappa)[0])
        ) / (2 * h)
    # central differences on O(0.1 m) trig expressions: truncation ~h^2 = 1e-12,
    # rounding ~eps*0.1/h ~ 1e-11
    np.testing.assert_allclose(Phi, Phi_fd, atol=1e-8)
    # Phi_dot qd = d/ds [Phi(q + s qd) qd] at s = 0
    gamma_fd = (
        constraints(P, q + h * qd, qd, kappa)[1] @ qd
        - constraints(P, q - h * qd, qd, kappa)[1] @ qd
    ) / (2 * h)
    np.testing.assert_allclose(gamma, gamma_fd, atol=1e-6 * (1 + np.abs(gamma_fd).max()))


@settings(max_examples=40, deadline=None)
@given(q=states)
def test_pose_hessians_match_finite_differences(q):
    q = np.array(q)
    g = Geometry(P, *q[:5])
    H = pose_hessians(g)
    h = 1e-6
    for j in range(3):
        e = np.zeros(9)
        e[j] = h
        dPhi = (
            constraints(P, q + e, [0] * 9)[1][:, :3] - constraints(P, q - e, [0] * 9)[1][:, :3]
        ) / (2 * h)
        np.testing.assert_allclose(H[:, :, j], dPhi, atol=1e-8)
