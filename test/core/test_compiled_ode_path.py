"""scipy's integrators on the compiled right-hand side give the reference path's run.

:class:`~soft_gripper.core.steppers.OdeSolverSegments` calls the compiled kernels
(:meth:`FastPinch.held_functions`, :func:`sample_block`) where they load and the
reference Python (:meth:`PinchSystem.rhs`, :meth:`PinchSystem.evaluate`) otherwise;
radau and bdf factorise in LAPACK directly (:mod:`core.integrators.lapack_lu`).
Each run here is made both ways: the two compute the same model, so the same steps
and the same samples, to far below the integrator's tolerance.

radau runs compiled where the kernels load (:mod:`core.integrators.compiled_radau`,
its whole step one kernel call), scipy's Radau otherwise.  It is checked here against
independent sources: its coefficients against scipy's constants (written out by hand
there, derived from the tableau here); every step of a piece against scipy's Radau on
the same compiled right-hand side and Jacobian (the same algorithm: the same steps,
counters and states to rounding); its dense output against scipy's; and whole runs
against a much tighter reference solution of another method.
"""

from __future__ import annotations

import os
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import Radau as ScipyRadau

from soft_gripper.core import fast, steppers
from soft_gripper.core.dynamics import Inputs
from soft_gripper.core.integrators import INTEGRATORS, compiled_radau, lapack_lu, resolve_settings
from soft_gripper.core.results import SAMPLE_COLUMNS
from soft_gripper.core.scene import scene_from_dict
from soft_gripper.core.simulation import build_system, held_segments, simulate

#: short scenes of each kernel variant: PID with d_t, PID without d_t, prescribed joints
#: with an external force (the joint motion evaluated at every right-hand side call)
SCENES = {
    "dt_dyn": {"name": "dt_dyn", "schedule": {"hold_s": 0.1, "motions_deg": [[6, 6], [8, 4]]}},
    "nodt_dyn": {
        "name": "nodt_dyn",
        "effects": {"tangential_deformation": False},
        "schedule": {"hold_s": 0.1, "motions_deg": [[6, 6], [4, 8]]},
    },
    "dt_pre": {
        "name": "dt_pre",
        "effects": {"finger_dynamics": False, "controller": "none", "external_force": True},
        "schedule": {"ramp_s": 0.1, "motions_deg": [{"theta_deg": [6, 6], "hold_s": 0.3}]},
        "external_force": [
            {"t_start_s": 0.15, "t_end_s": 0.2, "force_N": [-2.0, 0.0], "point_m": [0.0, 0.03]}
        ],
    },
}


RTOL = 1e-6
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _both(monkeypatch, scene, integrator):
    compiled = simulate(scene, integrator=integrator, rtol=RTOL)
    with monkeypatch.context() as m:
        m.setattr(steppers, "compiled_pinch", lambda system: None)
        reference = simulate(scene, integrator=integrator, rtol=RTOL)
    return compiled, reference


def _stepper(variant):
    scene = scene_from_dict(SCENES[variant], source=f"<{variant}>")
    return steppers.make_stepper(resolve_settings("radau"), build_system(scene)), scene


@pytest.mark.parametrize("variant", sorted(SCENES))
def test_the_compiled_functions_and_rows_are_the_reference_ones_at_the_same_states(
    monkeypatch, variant
):
    st, scene = _stepper(variant)
    assert st.fp is not None
    system = st.system
    r = simulate(scene, integrator="radau", rtol=RTOL)
    nq = system.nq
    # the run's states at its samples (the prescribed joints are not part of the state)
    cols = [SAMPLE_COLUMNS.index(n) for n in system.coordinate_names]
    dcols = [
        SAMPLE_COLUMNS.index(n + "d") for n in system.coordinate_names if n + "d" in SAMPLE_COLUMNS
    ]
    for t0, t1, inputs in held_segments(
        scene, Inputs(joint_motion=None if scene.effects.finger_dynamics else scene.joint_schedule)
    ):
        fun, jac = st.fp.held_functions(t0, inputs)
        rows = r.samples[(r.samples[:, 0] >= t0) & (r.samples[:, 0] < t1)]
        ts = rows[:, 0]
        Ys = np.zeros((len(rows), system.ny))
        Ys[:, :nq] = rows[:, cols]
        if len(dcols) == nq:
            Ys[:, nq : 2 * nq] = rows[:, dcols]
        Ys[:, 2 * nq :] = 1e-3  # any PID integrals
        # the same formulas in another order: rounding, up to 1e-8 of the largest entry
        # where a massless coordinate's acceleration is a difference of large terms
        for t, y in zip(ts[::7], Ys[::7]):
            f_ref = system.rhs(t, y, inputs)
            J_ref = fast.python_jacobian(system, t, y, inputs)
            np.testing.assert_allclose(fun(t, y), f_ref, rtol=1e-9, atol=1e-8 * np.abs(f_ref).max())
            np.testing.assert_allclose(jac(t, y), J_ref, rtol=1e-9, atol=1e-9 * np.abs(J_ref).max())
        # the vectorised rows against PinchSystem.evaluate one state at a time
        fast_rows = st.sample(ts, Ys, inputs)
        st.fp = None
        ref_rows = st.sample(ts, Ys, inputs)
        st.fp = steppers.compiled_pinch(system)
        for i, c in enumerate(SAMPLE_COLUMNS):
            a, b = fast_rows[:, i], ref_rows[:, i]
            tol = 1e-9 * np.nanmax(np.abs(b), initial=0.0) + 1e-15
            np.testing.assert_allclose(a, b, rtol=0, atol=tol, err_msg=c)


@pytest.mark.parametrize("variant", sorted(SCENES))
@pytest.mark.parametrize("integrator", ["radau", "bdf"])
def test_the_compiled_path_agrees_with_the_reference_path_within_the_tolerance(
    monkeypatch, variant, integrator
):
    """The whole run both ways: the same model to rounding, so the runs differ by at most
    the integrator's own error (the step sequences may differ: BDF's order choice
    turns on rounding)."""
    scene = scene_from_dict(SCENES[variant], source=f"<{variant}>")
    fast_run, ref = _both(monkeypatch, scene, integrator)
    assert fast_run.samples.shape == ref.samples.shape
    assert abs(fast_run.steps - ref.steps) <= 0.1 * ref.steps, (fast_run.steps, ref.steps)
    for name in fast_run.system.coordinate_names:
        i = SAMPLE_COLUMNS.index(name)
        a, b = fast_run.samples[:, i], ref.samples[:, i]
        # 10x the local tolerance rtol |x| + atol (atol = 1e-3 rtol)
        tol = 10 * (RTOL * np.max(np.abs(b)) + 1e-3 * RTOL)
        assert np.max(np.abs(a - b)) <= tol, (name, np.max(np.abs(a - b)), tol)


def test_the_steppers_use_the_compiled_kernels_where_they_load():
    st, _ = _stepper("dt_dyn")
    assert st.fp is not None and st.fp is steppers.compiled_pinch(st.system)


def _stiff(t, y):
    return np.array([-1e4 * (y[0] - np.cos(t)), y[0] - 2.0 * y[1]])


def _stiff_jac(t, y):
    return np.array([[-1e4, 0.0], [1.0, -2.0]])


def test_radau_with_lapack_lu_is_scipys_radau_step_for_step():
    runs = []
    for cls in (lapack_lu.Radau, ScipyRadau):
        s = cls(_stiff, 0.0, np.array([0.0, 0.0]), 2.0, rtol=1e-8, atol=1e-10, jac=_stiff_jac)
        ts = []
        while s.status == "running":
            s.step()
            ts.append(s.t)
        runs.append((np.array(ts), s.y.copy(), s.nfev, s.nlu))
    (t1, y1, f1, l1), (t2, y2, f2, l2) = runs
    assert (f1, l1) == (f2, l2) and len(t1) == len(t2)
    np.testing.assert_allclose(t1, t2, rtol=0, atol=1e-15)
    np.testing.assert_allclose(y1, y2, rtol=1e-13, atol=0)


@pytest.mark.parametrize("cls", [lapack_lu.Radau, lapack_lu.BDF])
def test_a_non_finite_newton_matrix_raises_as_scipys_lu_does(cls):
    # a trial state beyond the model's validity: the step must raise ValueError (the
    # steppers' diagnosis), never factorise NaN silently
    s = cls(_stiff, 0.0, np.array([0.0, 0.0]), 1.0, jac=_stiff_jac)
    with pytest.raises(ValueError, match="infs or NaNs"):
        s.lu(np.full((2, 2), np.nan))
    LU = s.lu(np.eye(2))
    with pytest.raises(ValueError, match="infs or NaNs"):
        s.solve_lu(LU, np.array([np.inf, 0.0]))
    np.testing.assert_allclose(s.solve_lu(LU, np.array([1.0, 2.0])), [1.0, 2.0])


def test_the_coefficients_are_scipys():
    # scipy writes them out as literals (radau.py); here they come from the tableau
    from scipy.integrate._ivp import radau as R

    ref = np.concatenate(
        [
            R.C,
            R.E,
            [R.MU_REAL, R.MU_COMPLEX.real, R.MU_COMPLEX.imag],
            R.T.ravel(),
            R.TI.ravel(),
            R.P.ravel(),
        ]
    )
    np.testing.assert_allclose(compiled_radau.coefficients(), ref, rtol=1e-13, atol=1e-14)


def _piece(variant, k):
    """The k-th held piece of a short scene: (system, t0, t1, y0, inputs)."""
    scene = scene_from_dict(SCENES[variant], source=f"<{variant}>")
    system = build_system(scene)
    pieces = list(
        held_segments(
            scene,
            Inputs(joint_motion=None if scene.effects.finger_dynamics else scene.joint_schedule),
        )
    )
    y0 = system.state_from_full(scene.initial_q())
    t0, t1, inputs = pieces[k]
    if k:  # a state away from the initial one: the run's sample nearest to the piece's start
        r = simulate(scene, integrator="rodas4", rtol=1e-8)
        y0 = _state(system, r.samples[np.argmin(np.abs(r.samples[:, 0] - t0))])
    return system, t0, t1, y0, inputs


def _state(system, row):
    nq = system.nq
    y = np.zeros(system.ny)
    for i, name in enumerate(system.coordinate_names):
        y[i] = row[SAMPLE_COLUMNS.index(name)]
        if name + "d" in SAMPLE_COLUMNS:
            y[nq + i] = row[SAMPLE_COLUMNS.index(name + "d")]
    return y


def _pair(variant, k, rtol):
    system, t0, t1, y0, inputs = _piece(variant, k)
    fp = fast.fast_for(system)
    fun, jac = fp.held_functions(t0, inputs)
    U, G = fp.vectors(t0, inputs)
    kernel = getattr(fp._k, f"radau_{fp.variant}")
    opts = dict(rtol=rtol, atol=1e-3 * rtol, jac=jac)
    ref = ScipyRadau(fun, t0, y0, t1, **opts)
    pinch = (fp.P, U, G, fast.ramp_vector(system, t0, inputs))
    new = compiled_radau.CompiledRadau(fun, t0, y0, t1, kernel=kernel, pinch=pinch, **opts)
    return ref, new


@pytest.mark.parametrize("variant,k", [("dt_dyn", 1), ("nodt_dyn", 1), ("dt_pre", 1)])
def test_every_step_is_scipys_radau_step(variant, k):
    """The same method: the same steps, states and dense output to rounding at first,
    and the same piece within the tolerance after.

    Rounding alone (another LU's pivoting, the error estimate's cancellation) moves the
    step sizes by ~1e-9 at once and grows along a piece: scipy's own Radau from an
    initial state moved by one rounding drifts as far (half the local tolerance after 60
    steps of the dt_dyn piece).  So the first 10 steps are compared to 10 % of the local
    tolerance, the whole piece by its end state and counters.
    """
    ref, new = _pair(variant, k, 1e-6)
    n = 0
    while ref.status == "running" or new.status == "running":
        if ref.status == "running":
            ref.step()
        if new.status == "running":
            new.step()
        n += 1
        if n > 10:
            continue
        assert new.status == ref.status
        assert abs(new.t - ref.t) <= 1e-6 * ref.step_size, (n, new.t, ref.t)
        scale = 1e-6 * np.abs(ref.y) + 1e-9
        # at the same time: scipy's collocation polynomial at the compiled step's end
        assert np.max(np.abs(new.y - ref.dense_output()(new.t)) / scale) < 0.1, n
        # the dense output inside the step: the same collocation polynomial
        s = ref.t_old + np.array([0.25, 0.5, 0.9]) * (ref.t - ref.t_old)
        d = np.abs(new.dense_output()(s) - ref.dense_output()(s))
        assert np.max(d / scale[:, None]) < 0.1, n
    assert new.status == ref.status == "finished" and new.t == ref.t
    assert n > 20
    np.testing.assert_allclose(new.y, ref.y, rtol=10e-6, atol=10e-9)
    for a, b in ((new.nfev, ref.nfev), (new.njev, ref.njev), (new.nlu, ref.nlu)):
        assert abs(a - b) <= 0.1 * b + 2, (variant, (new.nfev, new.njev, new.nlu), ref)


def test_the_compiled_radau_raises_on_a_non_finite_newton_matrix_as_scipys_lu_does():
    ref, new = _pair("dt_dyn", 0, 1e-6)
    new._J[0, 0] = np.nan
    new._state[4] = 0.0  # the LUs to be refactorised from the planted J
    with pytest.raises(ValueError, match="infs or NaNs"):
        new.step()


@pytest.mark.parametrize("variant", ["dt_dyn", "dt_pre"])
def test_the_error_is_within_the_tolerance_and_shrinks_with_it(variant):
    """Against rodas4 at rtol 1e-11 (another method, far below the tolerances here):
    the compiled Radau's global error at rtol 1e-5 and 1e-7 stays within 10 rtol of the
    coordinates' range, and is smaller at the tighter tolerance."""
    scene = scene_from_dict(SCENES[variant], source=f"<{variant}>")
    exact = simulate(scene, integrator="rodas4", rtol=1e-11)
    errs = []
    for rtol in (1e-5, 1e-7):
        r = simulate(scene, integrator="radau", rtol=rtol)
        assert r.samples.shape == exact.samples.shape
        e = 0.0
        for name in r.system.coordinate_names:
            i = SAMPLE_COLUMNS.index(name)
            b = exact.samples[:, i]
            e = max(e, np.max(np.abs(r.samples[:, i] - b)) / (np.max(np.abs(b)) + 1e-3))
        assert e <= 10 * rtol, (rtol, e)
        errs.append(e)
    assert errs[1] < 0.1 * errs[0], errs


def test_radau_runs_compiled_where_the_kernels_load_and_scipys_otherwise():
    scene = scene_from_dict(SCENES["dt_dyn"], source="<dt_dyn>")
    system = build_system(scene)
    st = steppers.make_stepper(resolve_settings("radau"), system)
    assert st.compiled_step[0] is compiled_radau.CompiledRadau
    # the finite-difference opt-out and a record without a compiled step: scipy's
    fd = steppers.make_stepper(resolve_settings("radau", jacobian="finite-difference"), system)
    assert fd.compiled_step is None
    INTEGRATORS["radau"] = replace(INTEGRATORS["radau"], compiled_step=None)
    try:
        assert steppers.make_stepper(resolve_settings("radau"), system).compiled_step is None
    finally:
        del INTEGRATORS["radau"]  # the built-in record again
    assert INTEGRATORS["radau"].compiled_step is not None


def test_a_catalogue_radau_scene_compiled_is_scipys_run():
    """hard/kp_x10 (radau, rtol 1e-6, PID gains x10) compiled and with scipy's Radau on the
    same compiled right-hand side and Jacobian: the same steps within 10 %, the samples
    within 10 rtol."""
    from soft_gripper.io.scene_files import load_scene

    scene = load_scene(os.path.join(ROOT, "config", "scenes", "hard", "kp_x10.yaml"))
    assert scene.integrator.name == "radau"
    fast_run = simulate(scene)
    st = steppers.make_stepper(resolve_settings(scene=scene.integrator), fast_run.system)
    assert st.compiled_step is not None  # the run above was the compiled one
    INTEGRATORS["radau"] = replace(INTEGRATORS["radau"], compiled_step=None)
    try:
        ref = simulate(scene)
    finally:
        del INTEGRATORS["radau"]
    assert abs(fast_run.steps - ref.steps) <= 0.1 * ref.steps, (fast_run.steps, ref.steps)
    rtol = scene.integrator.rtol
    for name in fast_run.system.coordinate_names:
        i = SAMPLE_COLUMNS.index(name)
        a, b = fast_run.samples[:, i], ref.samples[:, i]
        tol = 10 * (rtol * np.max(np.abs(b)) + 1e-3 * rtol)
        assert np.max(np.abs(a - b)) <= tol, (name, np.max(np.abs(a - b)), tol)
