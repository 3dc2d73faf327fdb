"""The compiled Rodas4 on prescribed fingers (finger_dynamics: false): the joint motion
is a function of time inside the kernel (issue 11).

* the kernel's inputs at a time (``prescribed_inputs``: the minimum-jerk law copied
  from core/joint_motion.py) are the scene's ``joint_motion``, its right-hand side is
  the reference :meth:`PinchSystem.rhs` there, and its ∂f/∂t (chain rule through the
  generated ∂q̈/∂U[6:12]) is the central difference of the reference rhs in time;
* rodas4 agrees with radau along the trajectory of every prescribed scene in
  ``config/scenes/`` (and a no-d_t variant), at a tolerance derived from the rtol;
* holding the inputs constant over a ramp segment (the kernel before issue 11) ends at
  a visibly wrong pose: the test that fails on the old behaviour.
"""

import dataclasses
import math

import numpy as np
import pytest
from deps import require

from soft_gripper.core import fast
from soft_gripper.core.dynamics import Inputs
from soft_gripper.core.simulation import SAMPLE_COLUMNS, build_system, simulate
from soft_gripper.core.validity import SimulationError
from soft_gripper.io.scene_files import load_scene

require("numba")  # the compiled kernels are what this module tests

#: every scene of config/scenes/ with prescribed fingers
PRESCRIBED = (
    "external_force",
    "hard/zero_viscosity",
    "hard/contact_about_to_open",
    "hard/contact_opens",
    "hard/zero_deformation_gravity",
    "hard/theta_p_near_limit",
)


def _scene(name):
    if name == "external_force_no_dt":
        s = load_scene("external_force")
        return dataclasses.replace(
            s, effects=dataclasses.replace(s.effects, tangential_deformation=False)
        )
    return load_scene(name)


def _short(scene, horizon):
    """The scene cut at ``horizon`` s (the last motion shortened)."""
    motions, t = [], 0.0
    for m in scene.motions:
        if t >= horizon - 1e-12:
            break
        motions.append(dataclasses.replace(m, duration_s=min(m.duration_s, horizon - t)))
        t += motions[-1].duration_s
    return dataclasses.replace(scene, motions=tuple(motions))


@pytest.mark.parametrize("name", PRESCRIBED + ("external_force_no_dt",))
def test_kernel_inputs_rhs_and_time_derivative_match_the_reference(name):
    scene = _scene(name)
    system = build_system(scene)
    fp = fast.fast_for(system)
    k = fast.kernels().jit()
    inp = Inputs(joint_motion=scene.joint_schedule)
    ramp = min(scene.ramp_s, scene.motions[0].duration_s)
    y0 = system.state_from_full(scene.initial_q())
    rng = np.random.default_rng(3)
    jac_ft = getattr(k, f"jac_ft_{fp.variant}")
    rhs = getattr(k, f"rhs_{fp.variant}")
    checked = 0
    for t in (0.0, 0.21 * ramp, 0.5 * ramp, 0.93 * ramp, 1.4 * ramp):
        U, G = fp.vectors(0.0, inp)
        Q = fast.ramp_vector(system, 0.0, inp)
        Ul, dU = U.copy(), np.zeros(6)
        k.prescribed_inputs(t, Q, Ul, dU)
        np.testing.assert_allclose(Ul[6:12], scene.joint_motion(t), rtol=1e-14, atol=1e-15)
        # a state off the initial one: velocities and a small pose offset
        y = y0.copy()
        y[: system.nq] += (
            1e-5 * rng.standard_normal(system.nq) * np.r_[1, 1, 1, 0.1, 0.1, np.ones(system.nq - 5)]
        )
        y[system.nq : 2 * system.nq] = 1e-3 * rng.standard_normal(system.nq)
        f = np.empty(system.ny)
        rhs(y, fp.P, Ul, G, f)
        ref = system.rhs(t, y, inp)
        np.testing.assert_allclose(f, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
        J, ft = np.empty((system.ny, system.ny)), np.empty(system.ny)
        jac_ft(y, fp.P, Ul, G, J, dU, ft)
        # ∂f/∂t independently: central differences of the reference rhs in t (the ramp
        # is C^2 in t away from its ends; δ = 1e-6 s leaves a relative error ~1e-7)
        d = 1e-6 * ramp
        if abs(t - ramp) > 2 * d and t > 2 * d:
            fd = (system.rhs(t + d, y, inp) - system.rhs(t - d, y, inp)) / (2 * d)
            scale = max(np.abs(fd).max(), 1e-12)
            np.testing.assert_allclose(ft / scale, fd / scale, rtol=0, atol=1e-5)
            checked += 1
        if t > ramp:
            assert not np.any(ft)  # the hold: the rhs does not depend on t
    assert checked >= 3


#: Tolerance of the comparison.  rodas4 runs at RTOL (atol = 1e-3 RTOL, the integrator's
#: default), radau at 1e-2 RTOL as the reference.  Each accepted step keeps its estimated
#: local error below RTOL |y| + atol; the prescribed scenes are damped (c_n, c_t: errors of
#: earlier steps decay) or, without viscosity, a neutrally stable oscillation (they do not
#: grow), so the global error is taken as at most GLOBAL_FACTOR local tolerances: positions
#: (|y| <= 0.08 m) within GLOBAL_FACTOR * RTOL * 0.08 m, the object angle (|θ| <= 0.2 rad)
#: within GLOBAL_FACTOR * RTOL * 0.2 rad.  Measured (this test's runs): <= 3.6e-9 m
#: (zero_viscosity, the undamped one), <= 5e-12 m elsewhere, <= 8e-12 rad.
RTOL = 1e-7
GLOBAL_FACTOR = 10


@pytest.mark.parametrize("name", PRESCRIBED + ("external_force_no_dt",))
def test_rodas4_agrees_with_radau_on_prescribed_scenes(name):
    # 0.6 s: the ramps and their ends; external_force to 1.2 s: into its push (from 1.0 s)
    scene = _short(_scene(name), 0.6 if name != "external_force" else 1.2)

    def run(integrator, rtol):
        try:
            return simulate(
                scene, integrator=integrator, rtol=rtol, jacobian=integrator == "radau"
            ), None
        except SimulationError as e:
            return e.partial, e.diagnosis

    a, da = run("rodas4", RTOL)
    b, db = run("radau", 1e-2 * RTOL)
    assert (da is None) == (db is None), (da, db)
    if da is not None:
        # the same diagnosis, at the same time within the sampling interval
        assert (da.quantity, da.fingertip) == (db.quantity, db.fingertip)
        assert da.time_s == pytest.approx(db.time_s, abs=1.0 / scene.sample_rate_hz)
    n = min(len(a.samples), len(b.samples))
    assert n > 100
    np.testing.assert_array_equal(a.samples[:n, 0], b.samples[:n, 0])
    dlt = np.abs(a.samples[:n] - b.samples[:n]).max(0)
    col = SAMPLE_COLUMNS.index
    assert max(dlt[col(c)] for c in ("x", "y", "dn1", "dn2")) < GLOBAL_FACTOR * RTOL * 0.08, dlt
    assert dlt[col("theta")] < GLOBAL_FACTOR * RTOL * 0.2
    # the prescribed joints are the law at the sample times in both
    np.testing.assert_allclose(
        a.samples[:n, col("theta1")], b.samples[:n, col("theta1")], rtol=0, atol=1e-14
    )
    assert a.integrator == "rodas4" and a.steps > 0 and a.nfev == 6 * a.nlu


def test_holding_the_inputs_over_a_ramp_is_visibly_wrong():
    """The kernel with the joint motion of t0 held (Q[0] = 0: the behaviour before issue 11)
    ends the 0 -> 6 deg ramp of external_force with the fingers where they started: the
    object ~mm from where rodas4 with the ramp and radau put it."""
    scene = _short(load_scene("external_force"), 0.5)
    system = build_system(scene)
    fp = fast.fast_for(system)
    inp = Inputs(joint_motion=scene.joint_schedule)
    U, G = fp.vectors(0.0, inp)
    Q = fast.ramp_vector(system, 0.0, inp)
    V = np.array([system.params.delta_c, system.params.a])
    y0 = system.state_from_full(scene.initial_q())
    kern = getattr(fast.kernels(), f"rodas4s_{fp.variant}")
    ts = np.zeros(0)
    args = (1e-8, 1e-11, 1e-5, ts, 10**6, V)
    y_ramp = kern(0.0, 0.5, y0, fp.P, U, G, Q, *args)
    y_held = kern(0.0, 0.5, y0, fp.P, U, G, np.zeros_like(Q), *args)
    ref = simulate(scene, integrator="radau", rtol=1e-10, jacobian=True).final_state
    assert y_ramp[6] == 0 and y_held[6] == 0
    assert np.abs(y_ramp[0][:3] - ref[:3]).max() < 1e-8
    # the held inputs leave the fingers at 0 deg: no squeeze (dn ~ 0 instead of the 6 deg
    # ramp's ~7.9 mm) and the object ~1 mm higher (measured 1.02 mm)
    idn = system.index("dn1")
    assert ref[idn] > 5e-3 and abs(y_held[0][idn]) < 1e-6
    assert np.abs(y_held[0][:3] - ref[:3]).max() > 5e-4
    th = scene.joint_motion(0.5)
    assert th[0] == pytest.approx(math.radians(6.0))


def test_an_arbitrary_joint_motion_callable_is_refused_with_a_diagnosis():
    """Only the scene's minimum-jerk schedule is compiled: another callable is a diagnosis."""
    from soft_gripper.core.integrators import resolve_settings
    from soft_gripper.core.simulation import Rodas4Segments

    scene = _short(load_scene("external_force"), 0.1)
    system = build_system(scene)
    st = Rodas4Segments(resolve_settings("rodas4", rtol=1e-6), system)
    out = st.run(
        0.0,
        0.1,
        system.state_from_full(scene.initial_q()),
        Inputs(joint_motion=scene.joint_motion),
        np.array([0.05]),
    )
    assert out.diagnosis is not None and out.diagnosis.quantity == "integrator"
    assert "JointSchedule" in out.diagnosis.message and "radau" in out.diagnosis.message


def test_a_scene_without_an_integrator_runs_rodas4_with_prescribed_fingers_too():
    """One default integrator for every scene: a prescribed-finger scene that names none."""
    from soft_gripper.core.integrators import DEFAULT_INTEGRATOR
    from soft_gripper.core.scene import scene_from_dict

    scene = scene_from_dict(
        {
            "effects": {"finger_dynamics": False, "controller": "none"},
            "schedule": {"hold_s": 0.2, "ramp_s": 0.1, "motions_deg": [[3, 3]]},
        }
    )
    assert DEFAULT_INTEGRATOR == "rodas4" and scene.integrator.name == "rodas4"
    r = simulate(scene)
    assert r.integrator == "rodas4" and r.diagnosis is None and r.steps > 0
    assert r.samples[-1, SAMPLE_COLUMNS.index("theta1")] == pytest.approx(math.radians(3.0))
