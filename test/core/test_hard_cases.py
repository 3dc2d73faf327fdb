"""Hard cases (issue 5): the catalogue of ``config/scenes/hard/`` under every suitable integrator.

For each case and each integrator declared suitable for it in :data:`SUITABLE` the run must
complete with finite numbers, keep the constraint residuals below their bound for the whole
run, not gain energy where no work is put in, and settle on the equilibrium prediction where
the case settles.  Integrators not suitable (rk4 beyond its linear stability limit) must refuse
with the cause and the time.  Cases where the model itself leaves its validity must be
reported identically (quantity, fingertip, time within tolerance) by every integrator.
Finally, scenes sampled from declared parameter ranges either run with bounded residuals or
stop where the model leaves its validity (never an integrator failure), each in bounded wall
time, and enough of them run to the end.

Every run is done once per module (``_run`` is cached) and shared by the tests that look at
it.  Horizons are the scene files' own (0.1-0.8 s) except the 60 s hold, which uses the
fastest suitable integrator (radau with the analytic Jacobian: 4 s wall for 60 s, where rosenbrock_w2
at 1 ms takes 60 s).  The Table II x10 case (80 s simulated) takes 31 s wall with radau on an
idle 2-core machine (~150 s at load 7); SOFT_GRIPPER_SKIP_LONG_TESTS=1 skips it.  The whole
module: 40 s wall idle (measured: `.venv/bin/python -m pytest test/core/test_hard_cases.py`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os

import numpy as np
import pytest
from bounded import wall_deadline
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from soft_gripper.core.dynamics import Inputs
from soft_gripper.core.equilibrium import EquilibriumSolver
from soft_gripper.core.scene import Motion, scene_from_dict
from soft_gripper.core.simulation import build_system, simulate
from soft_gripper.core.stability import explicit_step_limit
from soft_gripper.core.validity import SimulationError, StepSizeRefused
from soft_gripper.io.scene_files import config_dir, load_scene

HARD = sorted(p.stem for p in (config_dir() / "scenes" / "hard").glob("*.yaml"))

# ----------------------------------------------------------------------------- declarations
#: Integrator settings by short name.  Adaptive methods at rtol 1e-6 (atol 1e-9, the
#: package default) with the analytic Jacobian; rosenbrock_w2 at the 1 ms control period.
SETTINGS = {
    "radau": dict(integrator="radau", rtol=1e-6),
    "bdf": dict(integrator="bdf", rtol=1e-6),
    "lsoda": dict(integrator="lsoda", rtol=1e-6),
    "rosenbrock_w2": dict(integrator="rosenbrock_w2", step_s=1e-3),
    # rk4 within its limit (2.18e-5 s with the PID, 1.39e-4 s with prescribed joints): the
    # timing reference of the validity events (its steps are 1e-5 / 1e-4 s)
    "rk4_1e-5": dict(integrator="rk4", step_s=1e-5),
    "rk4_1e-4": dict(integrator="rk4", step_s=1e-4),
}

#: Which integrators are suitable for which case that runs to its end (measured, see the
#: scene headers).  Not listed as suitable, with the measured reason:
#:   rosenbrock_w2 on kp_x10: stable but inaccurate on the -K_P/K_D mode at 1 ms: spurious cap-edge
#:     exit at 9 ms;
#:   rosenbrock_w2 on light_masses: rolling drift 2e-4 m (velocity-level rolling, 1 ms vs ~1e-4 s
#:     object modes);
#:   rosenbrock_w2 on the prescribed-ramp cases (zero_deformation_gravity, theta_p_near_limit,
#:     contact_about_to_open, zero_viscosity): the W-method has no df/dt term, so the
#:     time-dependent prescribed joints degrade it (holonomic residual up to 2e-4 m during the
#:     ramps);
#:   rk4 everywhere at a step beyond its limit (see test_rk4_beyond_its_limit_is_refused).
#: Where several suitable integrators cost the same information, one is run to keep the module
#: under its time budget (all three were measured on every case; see the scene headers).
SUITABLE = {
    "baumgarte_x10": ("radau", "rosenbrock_w2"),
    "baumgarte_x100": ("bdf", "rosenbrock_w2"),
    "kp_x10": ("bdf",),
    "hard_rubber": ("bdf", "rosenbrock_w2"),
    "light_masses": ("bdf",),
    "alternating_setpoints": ("bdf", "rosenbrock_w2"),
    "force_impulse": ("bdf", "rosenbrock_w2"),
    "zero_deformation_gravity": ("bdf",),
    "theta_p_near_limit": ("radau",),
    "contact_about_to_open": ("radau",),
    "zero_viscosity": ("bdf",),
    "long_hold_60s": ("radau",),
}

#: Cases where the model leaves its validity: the expected diagnosis, and who must report it.
LEAVES_VALIDITY = {
    "step_to_joint_limit": (
        ("cap_edge_angle", "right"),
        ("rk4_1e-5", "radau", "bdf", "rosenbrock_w2"),
    ),
    "contact_opens": (("dn", "right"), ("rk4_1e-4", "radau", "bdf", "rosenbrock_w2")),
}

#: Cases with no work put in once the joints are fixed (prescribed joints, no controller, no
#: external force): from this time on, T + U must not grow.
NO_WORK_AFTER_S = {
    "zero_deformation_gravity": 0.05,  # ramp_s
    "theta_p_near_limit": 0.3,
    "contact_about_to_open": 0.3,  # second motion starts at 0.2 s, ramp 0.1 s
    "zero_viscosity": 0.1,
}

#: Cases that settle by their end, on a stable equilibrium of the final joint angles.
#: Not contact_about_to_open: at d_n = 66 um the pads' tangential stiffness 2 pi E d_n (~96 N/m
#: each) against c_t = 300 N*s/m each relaxes the object's height with a time constant of
#: ~3 s, so at 0.7 s it still creeps (measured 0.19 mm from the prediction at |v| < 1e-4 m/s).
SETTLES = (
    "baumgarte_x10",
    "baumgarte_x100",
    "kp_x10",
    "hard_rubber",
    "light_masses",
    "force_impulse",
    "zero_deformation_gravity",
    "theta_p_near_limit",
    "long_hold_60s",
)

#: The long-horizon scenes are sampled at 100 Hz (the sampling, not the integration, would
#: otherwise dominate: 60 000 right-hand-side evaluations for the table).
SAMPLE_RATE = {"long_hold_60s": 100.0, "table2_x10": 100.0}

#: Holonomic residual bounds (m), whole run.  Adaptive at atol 1e-9: the Baumgarte loop relaxes
#: violations within 1/alpha, so the residual is the local error, measured <= 3.2e-10 m (bdf,
#: prescribed ramps); 1e-8 m leaves a factor 30.  rosenbrock_w2 at 1 ms: measured <= 6e-7 m (force
#: impulse), 4e-6 m while leaving validity; 2e-5 m is 0.25 % of the 8 mm grasp deformation
#: and a factor 5 over the worst measured.
HOLONOMIC_BOUND = {"radau": 1e-8, "bdf": 1e-8, "rosenbrock_w2": 2e-5}
#: Rolling drift bounds (m): velocity-level rolling integrates the local errors (docs/model.md
#: M14).  Adaptive: measured <= 6.4e-9 m (bdf, theta_p_near_limit), bound 1e-7 m; rosenbrock_w2:
#: measured <= 4.4e-6 m (hard_rubber), bound 3e-5 m.  The 60 s hold: measured 1.1e-10 m
#: (radau) -- it does not accumulate once settled -- so the same bound holds.
ROLLING_BOUND = {"radau": 1e-7, "bdf": 1e-7, "rosenbrock_w2": 3e-5}


# ----------------------------------------------------------------------------- helpers
@functools.lru_cache(maxsize=None)
def _run(case: str, integ: str):
    """(result, diagnosis or None) of one case under one integrator, run once per session."""
    scene = load_scene(case)
    kw = dict(SETTINGS[integ]) if integ in SETTINGS else {}
    try:
        return simulate(scene, jacobian=True, sample_rate_hz=SAMPLE_RATE.get(case), **kw), None
    except SimulationError as e:
        return e.partial, e.diagnosis


PAIRS = [(c, i) for c, ints in SUITABLE.items() for i in ints]


def test_the_catalogue_is_complete():
    required = {
        "baumgarte_x10",
        "baumgarte_x100",
        "kp_x10",
        "hard_rubber",
        "light_masses",
        "step_to_joint_limit",
        "alternating_setpoints",
        "force_impulse",
        "zero_deformation_gravity",
        "theta_p_near_limit",
        "contact_about_to_open",
        "zero_viscosity",
        "long_hold_60s",
        "table2_x10",
        "contact_opens",
        "release_under_gravity",
    }
    assert required <= set(HARD)
    for case in HARD:
        text = (config_dir() / "scenes" / "hard" / f"{case}.yaml").read_text()
        assert text.startswith("# HARD CASE"), case
        assert "Expected:" in text, case
        load_scene(case)  # every file is a valid scene


# ----------------------------------------------------------------------------- suitable runs
@pytest.mark.parametrize("case,integ", PAIRS)
def test_suitable_integrator_runs_to_the_end_with_bounded_residuals(case, integ):
    r, diag = _run(case, integ)
    assert diag is None, f"{case}/{integ} stopped: {diag}"
    assert r.sim_time_s == pytest.approx(r.scene.duration_s)
    assert np.all(np.isfinite(r.samples)) and np.all(np.isfinite(r.final_state))
    hol = max(m.max_holonomic_residual for m in r.motions)
    roll = max(m.max_rolling_drift for m in r.motions)
    assert hol < HOLONOMIC_BOUND[integ], (case, integ, hol)
    assert roll < ROLLING_BOUND[integ], (case, integ, roll)


@pytest.mark.parametrize("case,integ", [(c, i) for c, i in PAIRS if c in NO_WORK_AFTER_S])
def test_energy_does_not_grow_when_no_work_is_put_in(case, integ):
    r, diag = _run(case, integ)
    assert diag is None
    t = r.column("t")
    E = (r.column("T") + r.column("U"))[t >= NO_WORK_AFTER_S[case] + 1e-9]
    # Largest rise of T + U above its running minimum.  Physically D >= 0 makes it
    # non-increasing; numerically the integrator's local error (rtol 1e-6 on states whose
    # energy is O(0.2 J)) may wiggle it.  1e-6 J bounds that (measured below 1e-8 J) and is
    # six orders below the energies involved (the zero-viscosity oscillation alone is ~1e-3 J).
    rise = float(np.max(E - np.minimum.accumulate(E)))
    assert rise < 1e-6, (case, integ, rise)


def _equilibrium_of(r):
    scene = r.scene
    th = r.motions[-1].theta  # the joint angles the run settled at
    solver = EquilibriumSolver(
        scene.gripper, scene.effects, scene.kappa(), initial_pose=scene.initial_pose
    )
    return solver.solve(float(th[0]), float(th[1]))


@pytest.mark.parametrize("case,integ", [(c, i) for c, i in PAIRS if c in SETTLES])
def test_settled_pose_is_the_equilibrium_prediction(case, integ):
    r, diag = _run(case, integ)
    assert diag is None
    eq = _equilibrium_of(r)
    assert eq.is_grasp, (case, eq.stability)
    pose = r.motions[-1].pose
    # Settled: the object's velocity at the end is negligible (below 1e-4 m/s, rad/s).
    vel = np.abs([r.column(n)[-1] for n in ("xd", "yd", "thetad")])
    assert np.all(vel < 1e-4), (case, integ, vel)
    # Position: 2 um is 0.03 % of the object's sag and ~1e-4 of d_n (the PID runs end with the
    # joints still creeping by K_I, ~1e-6 rad/s), plus the run's rolling drift: a drift R of
    # (M4') is a shift of the contact constant kappa by R, which moves the equilibrium by as
    # much (rosenbrock_w2 on hard_rubber: drift 4.4e-6 m, pose off by 4.4e-6 m).
    drift = max(m.max_rolling_drift for m in r.motions)
    assert pose[:2] == pytest.approx(eq.pose[:2], abs=2e-6 + drift), (case, integ)
    # Orientation: 1e-5 rad; the symmetric cases are 0 up to round-off, force_impulse comes
    # back to ~2e-7 rad (its residual rotation after 0.3 s).
    assert pose[2] == pytest.approx(eq.theta, abs=1e-5), (case, integ)


# ----------------------------------------------------------------------------- explicit steps
#: (case, rk4 step): beyond the limit.  Stiffened cases at rk4's default 1e-5 s; the others at
#: 5e-5 s, beyond the 2.18e-5 s of the default grasp (1.39e-4 s with prescribed joints: there
#: alpha sets it, so 2e-4 s).
RK4_BEYOND = [
    ("baumgarte_x100", 1e-5),
    ("kp_x10", 1e-5),
    ("light_masses", 1e-5),
    ("baumgarte_x10", 2e-5),
    ("hard_rubber", 5e-5),
    ("force_impulse", 5e-5),
    ("alternating_setpoints", 5e-5),
    ("zero_viscosity", 2e-4),
]


@pytest.mark.parametrize("case,h", RK4_BEYOND)
def test_rk4_beyond_its_limit_is_refused_with_the_cause_and_the_time(case, h):
    scene = load_scene(case)
    with pytest.raises(StepSizeRefused) as ei:
        simulate(scene, integrator="rk4", step_s=h)
    d = ei.value.diagnosis
    assert isinstance(ei.value, ValueError)  # refused input: the CLI exits with 2
    assert d.quantity == "step_size" and d.time_s == 0.0 and d.value == h
    # the limit is the one from the spectrum at the initial state
    system = build_system(scene)
    inp = Inputs(theta_d=np.asarray(scene.motions[0].theta_d, float))
    if not scene.effects.finger_dynamics:
        inp.joint_motion = scene.joint_motion
    lim = explicit_step_limit(
        "rk4", system.jacobian(0.0, system.state_from_full(scene.initial_q()), inp)
    )
    assert d.limit == pytest.approx(lim.h_max_s, rel=1e-9) and d.limit < h
    for needle in ("stability limit", "h_max", "eigenvalue", "stiffness ratio", "t = 0.000000"):
        assert needle in d.message, needle
    assert ei.value.partial is not None and len(ei.value.partial.samples) == 0


def test_cli_refuses_rk4_beyond_its_limit_with_exit_code_2():
    import pathlib
    import subprocess
    import sys

    exe = str(pathlib.Path(sys.executable).parent / "soft-gripper")
    p = subprocess.run(
        [exe, "simulate", "baumgarte_x100", "--integrator", "rk4"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2, p.stderr  # refused input (docs/cli.md)
    assert "h_max = 1.393e-06 s" in p.stderr and "t = 0.000000 s" in p.stderr
    assert p.stdout == ""  # no numbers printed as if all were well


def test_rk4_within_its_limit_runs_and_agrees_with_radau():
    # alpha x10: limit 1.39e-5 s, so rk4's 1e-5 s is allowed.  20 ms horizon (2000 steps).
    scene = load_scene("baumgarte_x10")
    scene = dataclasses.replace(scene, motions=(Motion(scene.motions[0].theta_d, 0.02),))
    r = simulate(scene, integrator="rk4", step_s=1e-5)
    ref = simulate(scene, integrator="radau", rtol=1e-9, jacobian=True)
    # rk4 at h = 1e-5 s is 4th-order accurate (error ~h^4 * |lambda|^5 ... far below): the
    # 1e-8 m / 1e-7 rad differences are radau's rtol 1e-9 on states of 0.1 m / 0.1 rad.
    assert r.final_state[:5] == pytest.approx(ref.final_state[:5], abs=1e-7)


def test_refusal_happens_at_the_segment_where_the_limit_is_exceeded(monkeypatch):
    # The pinch's stiff spectrum (-alpha, -beta, -K_D/I_f) hardly depends on the state (the
    # limit at a settled grasp equals the one at first contact to 5 digits on every hard
    # case), so no shipped scene tightens its limit mid-run.  The per-segment plumbing is
    # checked by tightening the computed limit from the second segment on: the refusal then
    # names that segment's start, and the samples up to it are kept.
    from soft_gripper.core import steppers as sim

    calls = []

    def tightening(method, jac):
        calls.append(method)
        lim = explicit_step_limit(method, jac)
        return lim if len(calls) == 1 else dataclasses.replace(lim, h_max_s=lim.h_max_s / 10)

    monkeypatch.setattr(sim, "explicit_step_limit", tightening)
    scene = scene_from_dict(
        {
            "schedule": {
                "motions_deg": [
                    {"theta_deg": [6, 6], "hold_s": 0.002},
                    {"theta_deg": [5, 5], "hold_s": 0.002},
                ]
            }
        }
    )
    with pytest.raises(StepSizeRefused) as ei:
        simulate(scene, integrator="rk4", step_s=1e-5)
    d = ei.value.diagnosis
    assert d.quantity == "step_size" and d.limit < 1e-5
    assert d.time_s == pytest.approx(0.002)
    assert "t = 0.002000" in d.message
    assert ei.value.partial.sim_time_s == pytest.approx(0.002)


# ----------------------------------------------------------------------------- leaving validity
@pytest.mark.parametrize("case", sorted(LEAVES_VALIDITY))
def test_every_integrator_reports_the_same_validity_event_at_the_same_time(case):
    (quantity, tip), integs = LEAVES_VALIDITY[case]
    events = {}
    for integ in integs:
        r, d = _run(case, integ)
        assert d is not None, f"{case}/{integ} did not stop"
        assert (d.quantity, d.fingertip) == (quantity, tip), (integ, d)
        assert r is not None and np.all(np.isfinite(r.samples))
        events[integ] = d.time_s
    ref_name = integs[0]
    ref, h_ref = events[ref_name], SETTINGS[ref_name]["step_s"]
    for t in events.values():
        # The event is detected at the end of the first accepted step past the crossing: never
        # before it (up to the reference's own step), and at most one step after.  rk4's small
        # fixed step is the timing reference; rosenbrock_w2's step is 1 ms; the adaptive methods take
        # steps of ~1 ms as the fingers accelerate into the pad (measured: radau 1.27 ms,
        # bdf 1.14 ms, rosenbrock_w2 0.65 ms after rk4 on the joint-limit step; 0.02-0.9 ms on the
        # contact opening).  1.5 ms bounds that lateness.
        assert t >= ref - h_ref - 1e-12, (case, events)
        assert t - ref <= 1.5e-3, (case, events)


# ----------------------------------------------------------------------------- singular release
def test_release_under_gravity_is_diagnosed_as_the_model_singularity():
    # found by the energy property (test_properties.py): the PID returns d_n to 0 from above
    # with the weight on the pads; bdf's step size collapses where the model is singular
    r, d = _run("release_under_gravity", "bdf")
    assert d is not None and (d.quantity, d.fingertip) == ("integrator", "right"), d
    assert 0.90 < d.time_s < 0.92, d
    assert "about to open" in d.message and "singular" in d.message
    assert "numerical failure" not in d.message  # not "try another integrator"
    assert -r.scene.gripper.delta_c <= d.value < 1e-3 * r.scene.gripper.a  # dn there
    # the samples up to there: the joints near 0, the right pad nearly undeformed
    assert abs(r.column("theta1")[-1]) < math.radians(0.1)
    assert np.all(np.isfinite(r.samples))


@pytest.mark.skipif(
    os.environ.get("SOFT_GRIPPER_SKIP_LONG_TESTS") == "1",
    reason="SOFT_GRIPPER_SKIP_LONG_TESTS=1: lsoda takes ~40 s to get there",
)
def test_release_under_gravity_lsoda_stall_is_stopped_not_a_hang():
    # LSODA's steps collapse to 1e-14 s without scipy reporting failure; simulate() stops
    # it (STEP_FLOOR_STEPS steps below STEP_FLOOR_REL) at the same time as bdf
    _, d_bdf = _run("release_under_gravity", "bdf")
    with wall_deadline(300.0, "lsoda on release_under_gravity"):
        _, d = _run("release_under_gravity", "lsoda")
    assert d is not None and (d.quantity, d.fingertip) == ("integrator", "right"), d
    assert "stalled" in d.message and "about to open" in d.message
    assert d.time_s == pytest.approx(d_bdf.time_s, abs=1e-3)


# ----------------------------------------------------------------------------- long horizon
def test_long_hold_stays_on_the_equilibrium_of_its_joint_angles():
    r, d = _run("long_hold_60s", "radau")
    assert d is None
    assert r.sim_time_s == pytest.approx(60.0)
    scene = r.scene
    solver = EquilibriumSolver(
        scene.gripper, scene.effects, scene.kappa(), initial_pose=scene.initial_pose
    )
    t = r.column("t")
    drift = max(m.max_rolling_drift for m in r.motions)
    # The PID integral keeps winding (K_I = 0.1 on the 0.54 deg offset), so the joints creep
    # (~1e-4 rad in 59 s) and the object with them (y: 5.7 um, measured): quasi-statically.  At
    # every checked time the pose is the equilibrium of the joint angles at that time, within
    # 2 um + the rolling drift (as in the settled-pose test).
    for tc in (2.0, 10.0, 30.0, 60.0):
        k = int(np.argmin(np.abs(t - tc)))
        eq = solver.solve(float(r.column("theta1")[k]), float(r.column("theta2")[k]))
        assert eq.is_grasp
        pose = np.array([r.column(n)[k] for n in ("x", "y", "theta")])
        assert pose[:2] == pytest.approx(eq.pose[:2], abs=2e-6 + drift), tc
        assert pose[2] == pytest.approx(eq.theta, abs=1e-5), tc


@pytest.mark.skipif(
    os.environ.get("SOFT_GRIPPER_SKIP_LONG_TESTS") == "1",
    reason="SOFT_GRIPPER_SKIP_LONG_TESTS=1: skips the 80 s Table II x10 run "
    "(31 s wall with radau on an idle 2-core machine, ~150 s at load 7)",
)
def test_table2_repeated_ten_times_stays_bounded_and_on_the_equilibria():
    r, d = _run("table2_x10", "radau")
    assert d is None and r.sim_time_s == pytest.approx(80.0)
    assert np.all(np.isfinite(r.samples))
    assert max(m.max_holonomic_residual for m in r.motions) < HOLONOMIC_BOUND["radau"]
    assert max(m.max_rolling_drift for m in r.motions) < ROLLING_BOUND["radau"]
    # The repetitions do not repeat exactly: the PID integral carries over (no reset), adding
    # ~K_I * sum(offsets * 1 s) / K_P ~ 3e-5 rad per repetition to the joint angles (measured
    # spread over repetitions 2-10: 2.4e-4 rad).  Successive repetitions differ by less than
    # 1e-4 rad at every motion end: no jump, no accumulation beyond that integral.
    ends = np.array([np.r_[m.theta, m.pose] for m in r.motions]).reshape(10, 8, 5)
    step = np.abs(np.diff(ends[1:], axis=0))
    assert np.all(step[:, :, :2] < 1e-4), step.max(axis=(0, 1))
    # and each settled motion end sits on the equilibrium of its joint angles, except motion 7,
    # which lies beyond the fold (docs/model.md §8: no minimum, the object creeps)
    scene = r.scene
    solver = EquilibriumSolver(
        scene.gripper, scene.effects, scene.kappa(), initial_pose=scene.initial_pose
    )
    drift = max(m.max_rolling_drift for m in r.motions)
    for m in r.motions:
        if (m.index - 1) % 8 == 6:
            continue
        eq = solver.solve(float(m.theta[0]), float(m.theta[1]))
        # 2e-6 m + drift as above; 1e-5 m more: motion ends are 1 s after a step, where the
        # PID integral still moves the joints by ~1e-5 rad/s
        assert m.pose[:2] == pytest.approx(eq.pose[:2], abs=1.2e-5 + drift), m.index


# ----------------------------------------------------------------------------- fuzzing
#: Diagnoses a fuzzed run may stop with: the model leaving its validity (validity.py) and,
#: for rk4 only, a step beyond its stability limit (refused input).  An integrator failure
#: ("integrator") or a non-finite state ("state") is NOT a pass: the adaptive methods run
#: at rtol 1e-6 and rosenbrock_w2 at 1 ms on scenes within these ranges either finish or report
#: where the model stops being valid.
VALIDITY = {"dn", "cap_edge_angle", "tension"}
#: Declared fuzzing ranges (multiples of Table I / the paper's gains; angles in degrees
#: within the joint limits).
RANGES = {
    "E": (0.3, 30.0),
    "alpha": (0.3, 30.0),
    "beta": (0.3, 30.0),
    "m": (0.1, 3.0),
    "I_f": (0.1, 3.0),
    "kp": (0.1, 10.0),
    "c": (0.0, 2.0),
    "theta1_deg": (-15.0, 20.0),
    "theta2_deg": (-15.0, 20.0),
}
FUZZ_HORIZON_S = 0.03
FUZZ_DEADLINE_S = 60.0
FUZZ_EXAMPLES = 12
#: At least this many of the FUZZ_EXAMPLES runs must reach the horizon (measured: 8 of 12
#: with the fixed derandomized sequence): a run that stops at once on every example would
#: otherwise pass.
FUZZ_MIN_FINISHED = 4


def _f(name):
    lo, hi = RANGES[name]
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def test_fuzzed_scenes_run_or_stop_with_a_validity_diagnosis():
    outcomes = []

    @settings(
        max_examples=FUZZ_EXAMPLES,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=[HealthCheck.too_slow],
    )
    @given(
        E=_f("E"),
        alpha=_f("alpha"),
        beta=_f("beta"),
        m=_f("m"),
        I_f=_f("I_f"),
        kp=_f("kp"),
        c=_f("c"),
        th1=_f("theta1_deg"),
        th2=_f("theta2_deg"),
        gravity=st.booleans(),
        integ=st.sampled_from(["bdf", "radau", "rosenbrock_w2", "rk4"]),
        h_rk4=st.sampled_from([1e-5, 5e-5]),
    )
    def one(E, alpha, beta, m, I_f, kp, c, th1, th2, gravity, integ, h_rk4):
        scene = scene_from_dict(
            {
                "gripper": {
                    "E": 0.232e6 * E,
                    "alpha": 2e4 * alpha,
                    "beta": 1e4 * beta,
                    "m": 0.3 * m,
                    "I_obj": 125e-6 * m,
                    "I_f": 125e-6 * I_f,
                    "c_n": 300.0 * c,
                    "c_t": 300.0 * c,
                },
                # K_D scaled by sqrt(K_P) keeps the finger mode's damping ratio
                "pid": {"p": 300.0 * kp, "d": 14.0 * math.sqrt(kp)},
                "effects": {"gravity": gravity},
                "schedule": {"motions_deg": [{"theta_deg": [th1, th2], "hold_s": FUZZ_HORIZON_S}]},
            },
            source="<fuzz>",
        )
        kw = {"rk4": dict(step_s=h_rk4), "rosenbrock_w2": dict(step_s=1e-3)}.get(
            integ, dict(rtol=1e-6)
        )
        with wall_deadline(FUZZ_DEADLINE_S, f"{integ} on a fuzzed scene"):
            try:
                r = simulate(scene, integrator=integ, jacobian=True, **kw)
            except SimulationError as e:
                d = e.diagnosis
                allowed = VALIDITY | ({"step_size"} if integ == "rk4" else set())
                assert d.quantity in allowed, (integ, d)
                assert math.isfinite(d.time_s) and 0.0 <= d.time_s <= FUZZ_HORIZON_S
                assert d.message
                outcomes.append(d.quantity)
                return
        assert r.sim_time_s == pytest.approx(FUZZ_HORIZON_S)
        assert np.all(np.isfinite(r.samples))
        hol = max(m.max_holonomic_residual for m in r.motions)
        # bounded residual: the loosest of the per-integrator bounds above (rosenbrock_w2's); rk4
        # inside its limit and the adaptive methods are orders below it
        assert hol < HOLONOMIC_BOUND["rosenbrock_w2"], (integ, hol)
        outcomes.append("finished")

    one()
    assert outcomes.count("finished") >= FUZZ_MIN_FINISHED, outcomes
