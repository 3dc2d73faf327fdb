"""Fingertip force laws against the closed forms of docs/model.md (M5, M6) and the paper's Fig. 7."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from soft_gripper.core import fingertip as ft
from soft_gripper.core.params import GripperParams

E = GripperParams().E
A = GripperParams().a
D_FIG7 = np.array([2.0, 4.0, 6.0, 7.5]) * 1e-3  # m (paper, Fig. 7)
THP_FIG7 = np.radians(np.arange(-40, 41, 5))  # rad


def test_parallel_force_equals_closed_form_at_fig7_points():
    d, th = np.meshgrid(D_FIG7, THP_FIG7, indexing="ij")
    F = ft.parallel_normal_force(d, th, E)
    expected = math.pi * E * d**2 / np.cos(th)  # paper eq. 2
    # same arithmetic in another order: agreement to a few ulps
    np.testing.assert_allclose(F, expected, rtol=1e-14)
    # one value by hand: d = 4 mm, theta_p = 0 -> pi * 0.232e6 * 16e-6 = 11.6616 N
    assert F[1, 8] == pytest.approx(11.661591930, rel=1e-9)


def test_parallel_force_is_minimal_at_zero_relative_angle():
    F = ft.parallel_normal_force(D_FIG7[:, None], THP_FIG7[None, :], E)
    assert np.all(np.argmin(F, axis=1) == list(THP_FIG7).index(0.0))
    # and symmetric in theta_p
    np.testing.assert_allclose(F, F[:, ::-1], rtol=1e-14)


def test_radial_force_is_independent_of_relative_angle():
    F = ft.radial_force(D_FIG7[:, None], THP_FIG7[None, :], E)
    assert F.shape == (4, len(THP_FIG7))
    np.testing.assert_array_equal(F, F[:, :1].repeat(len(THP_FIG7), 1))
    np.testing.assert_allclose(F[:, 0], math.pi * E * D_FIG7**2, rtol=1e-15)


def test_energy_closed_forms_and_tangential_force_at_zero_angle():
    d, dt, th = 0.005, 0.0007, 0.3
    for sigma in (-1.0, 1.0):
        U = ft.parallel_energy(d, dt, th, E, sigma)
        exp = (
            math.pi
            * E
            * (d**3 / (3 * math.cos(th) ** 2) + d * dt**2 + sigma * d**2 * dt * math.tan(th))
        )
        assert U == pytest.approx(exp, rel=1e-14)
    # paper eq. 4: at theta_p = 0 the tangential force is 2 pi E d d_t
    assert ft.parallel_gradient(d, dt, 0.0, E)[1] == pytest.approx(
        2 * math.pi * E * d * dt, rel=1e-14
    )
    # dU/dd at d_t = 0 is the normal force of eq. 2 times 1/cos: F_perp / cos theta_p
    assert ft.parallel_gradient(d, 0.0, th, E)[0] == pytest.approx(
        ft.parallel_normal_force(d, th, E) / math.cos(th), rel=1e-14
    )
    assert ft.radial_energy(d, E) == pytest.approx(math.pi * E * d**3 / 3, rel=1e-15)


def test_no_force_without_contact():
    assert ft.parallel_energy(-1e-3, 1e-3, 0.2, E) == 0.0
    assert all(g == 0.0 for g in ft.parallel_gradient(-1e-3, 1e-3, 0.2, E))
    np.testing.assert_array_equal(ft.parallel_hessian(-1e-3, 1e-3, 0.2, E), np.zeros((3, 3)))
    assert ft.radial_force(-1e-3, 0.0, E) == 0.0


def _fd_grad(f, x, h):
    g = np.zeros(3)
    for i in range(3):
        e = np.zeros(3)
        e[i] = h[i]
        g[i] = (f(*(x + e)) - f(*(x - e))) / (2 * h[i])
    return g


@pytest.mark.parametrize("sigma", [-1.0, 1.0])
@pytest.mark.parametrize("x", [(0.002, 0.0003, -0.4), (0.006, -0.001, 0.25), (0.0075, 0.0, 0.0)])
def test_gradient_and_hessian_match_central_differences(x, sigma):
    x = np.array(x)
    h = np.array([1e-7, 1e-7, 1e-6])
    U = lambda d, t, th: ft.parallel_energy(d, t, th, E, sigma)  # noqa: E731
    g = np.array(ft.parallel_gradient(*x, E, sigma))
    # central differences: truncation O(h^2 U''') ~ 1e-9 relative here; rounding
    # eps*U/h ~ 1e-16*0.1/1e-7 = 1e-10 absolute -> 1e-6 relative is a safe bound
    np.testing.assert_allclose(g, _fd_grad(U, x, h), rtol=1e-6, atol=1e-6)
    H = ft.parallel_hessian(*x, E, sigma)
    Hfd = np.array(
        [
            _fd_grad(lambda d, t, th, i=i: ft.parallel_gradient(d, t, th, E, sigma)[i], x, h)
            for i in range(3)
        ]
    )
    np.testing.assert_allclose(H, Hfd, rtol=1e-5, atol=1e-3)
    np.testing.assert_allclose(H, H.T, rtol=1e-14)


@settings(max_examples=200, deadline=None)
@given(
    d=st.floats(0.0, 0.9 * A),
    d2=st.floats(0.0, 0.9 * A),
    th=st.floats(-1.2, 1.2),
    dt=st.floats(-0.005, 0.005),
)
def test_force_laws_nonnegative_and_monotone_in_d(d, d2, th, dt):
    lo, hi = sorted((d, d2))
    for law in (lambda x: ft.parallel_normal_force(x, th, E), lambda x: ft.radial_force(x, th, E)):
        assert law(lo) >= 0.0
        assert law(hi) >= law(lo)
    # the elastic energy of the parallel model is non-negative for |sigma d tan| <= 2|dt| ...
    # in general it is not (the coupling term), but the perpendicular part always is
    assert ft.parallel_energy(hi, 0.0, th, E) >= ft.parallel_energy(lo, 0.0, th, E) >= 0.0


def test_vectorised_shapes():
    d = np.linspace(0, 0.007, 5)[:, None]
    th = np.linspace(-0.5, 0.5, 7)[None, :]
    assert ft.parallel_energy(d, 0.001, th, E).shape == (5, 7)
    assert ft.parallel_hessian(d, 0.001, th, E).shape == (5, 7, 3, 3)
    assert ft.cap_edge_angle(d, th, A).shape == (5, 7)
