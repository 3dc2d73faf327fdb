"""Properties over scene families beyond the fixed catalogue (issue 12), with hypothesis.

1. Random geometry and gains within the documented family below: the command line either
   completes (exit 0) or stops with a named diagnosis (exit 1) -- never an exception, a
   hang, a library warning or exit 2 ("bad input": every scene here is valid).
2. Mirror symmetry: the gripper is symmetric about the y axis, so swapping the two
   fingers' set-points mirrors x and theta_obj and keeps y (and swaps the joints).
3. Energy balance on the settled parts of every motion: the work of the PID torques
   equals the change of kinetic + elastic + gravitational energy plus the viscous
   dissipation.

All three are derandomized (``derandomize=True``, no example database) and bounded in
wall time.  Derandomized is not a fixed set of examples: the seed is a digest of the test
function's source and hypothesis mixes in constants found in the modules loaded, so an
edit to the test, or a module loaded beside it (the full suite), draws other examples.  Where a property needs a given kind of example (the energy balance
needs settled motions), ``@example``s known to be of that kind are pinned, so the coverage
does not depend on the draw.  Measured cost on an idle 2-core machine: ~20 s for the module
(`.venv/bin/python -m pytest test/core/test_properties.py`).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import warnings

import numpy as np
import pytest
import yaml
from bounded import wall_deadline
from hypothesis import HealthCheck, Phase, assume, example, given, settings
from hypothesis import strategies as st

from soft_gripper import cli
from soft_gripper.core.scene import scene_from_dict
from soft_gripper.core.simulation import simulate
from soft_gripper.core.validity import SimulationError

#: Diagnoses with a name (validity.py): the model leaving its validity, an integrator's
#: numerical failure, a tension under policy stop.
NAMED = {"dn", "cap_edge_angle", "tension", "integrator"}

#: No shrinking: a failing example is reported as generated (shrinking the integrator runs
#: can take minutes), so a failure costs no more wall time than a pass.
SETTINGS = dict(
    deadline=None,
    derandomize=True,
    database=None,
    phases=[Phase.explicit, Phase.generate],
    suppress_health_check=[HealthCheck.too_slow],
)


def _scaled(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


# ----------------------------------------------------------------------------- 1. no exit 2
#: The scene family (multiples of Table I / the paper's gains).  The geometry keeps the
#: default start (x = 0, y = L, joints at 0) an undeformed contact -- W_fi = d_fi +
#: W_obj/2 + a -- as scene.py computes the initial state from the constraints (M3).
FAMILY = {
    "a": (0.6, 1.4),
    "W_obj": (0.7, 1.4),
    "L": (0.7, 1.4),
    "d_fi_m": (0.0, 0.008),
    "E": (0.3, 3.0),
    "c": (0.0, 2.0),
    "kp": (0.1, 10.0),
    "kd_ratio": (0.5, 2.0),
    "ki": (0.0, 10.0),
    "theta_deg": (-15.0, 20.0),
}
FAMILY_HOLD_S = 0.05
FAMILY_EXAMPLES = 20


def _family_scene(a, W_obj, L, d_fi, E, c, kp, kd_ratio, ki, th1, th2) -> dict:
    a_m, w_m = 0.020 * a, 0.049 * W_obj
    return {
        "name": "family",
        "gripper": {
            "a": a_m,
            "W_obj": w_m,
            "L": 0.0762 * L,
            "d_fi": d_fi,
            "W_fi": d_fi + 0.5 * w_m + a_m,
            "E": 0.232e6 * E,
            "c_n": 300.0 * c,
            "c_t": 300.0 * c,
        },
        # K_D scaled with sqrt(K_P) (times a ratio) keeps the finger mode's damping
        "pid": {"p": 300.0 * kp, "d": 14.0 * math.sqrt(kp) * kd_ratio, "i": ki},
        "schedule": {"hold_s": FAMILY_HOLD_S, "motions_deg": [[6, 6], [th1, th2]]},
    }


def test_random_geometry_and_gains_complete_or_stop_with_a_named_diagnosis(capsys):
    outcomes = []

    @settings(max_examples=FAMILY_EXAMPLES, **SETTINGS)
    @given(
        a=_scaled(*FAMILY["a"]),
        W_obj=_scaled(*FAMILY["W_obj"]),
        L=_scaled(*FAMILY["L"]),
        d_fi=_scaled(*FAMILY["d_fi_m"]),
        E=_scaled(*FAMILY["E"]),
        c=_scaled(*FAMILY["c"]),
        kp=_scaled(*FAMILY["kp"]),
        kd_ratio=_scaled(*FAMILY["kd_ratio"]),
        ki=_scaled(*FAMILY["ki"]),
        th1=_scaled(*FAMILY["theta_deg"]),
        th2=_scaled(*FAMILY["theta_deg"]),
    )
    def one(**kw):
        data = _family_scene(**kw)
        scene_from_dict(data, source="<family>")  # a valid scene
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "family.yaml")
            with open(path, "w") as f:
                yaml.safe_dump(data, f)
            capsys.readouterr()
            with (
                warnings.catch_warnings(record=True) as log,
                wall_deadline(60.0, "simulate on a family scene"),
            ):
                warnings.simplefilter("always")
                rc = cli.main(["simulate", path, "--json"])  # the scene's own integrator
            out = capsys.readouterr()
        assert rc in (cli.EXIT_OK, cli.EXIT_INVALID), (rc, out.err, data)
        assert not [w for w in log if issubclass(w.category, RuntimeWarning)], data
        assert "Traceback" not in out.err and "must not contain" not in out.err
        doc = json.loads(out.out)
        if rc == cli.EXIT_OK:
            assert doc["diagnosis"] is None
            assert doc["sim_time_s"] == pytest.approx(2 * FAMILY_HOLD_S)
            outcomes.append("finished")
        else:
            assert doc["diagnosis"]["quantity"] in NAMED, doc
            assert doc["diagnosis"]["message"] and "the run stopped" in out.err
            outcomes.append(doc["diagnosis"]["quantity"])

    one()
    # the family is not all failures: measured 14 of 20 finish (the rest: contact lost)
    assert outcomes.count("finished") >= FAMILY_EXAMPLES // 2, outcomes


# ----------------------------------------------------------------------------- 2. mirror
#: rodas4 at rtol 1e-8 (atol = rtol * 1e-3, the package default): the two runs' global
#: errors are independent, each bounded by MIRROR_GROWTH local tolerances (the grasp is
#: contractive: errors are damped, not amplified, measured differences below 1e-10), so the
#: mirror images may differ by at most 2 * MIRROR_GROWTH * (atol + rtol * |value|).
MIRROR_RTOL = 1e-8
MIRROR_GROWTH = 10.0
MIRROR_EXAMPLES = 8


@settings(max_examples=MIRROR_EXAMPLES, **SETTINGS)
@given(
    th1=_scaled(-10.0, 16.0), th2=_scaled(-10.0, 16.0), kp=_scaled(0.5, 3.0), gravity=st.booleans()
)
def test_swapping_the_set_points_mirrors_x_and_theta_and_keeps_y(th1, th2, kp, gravity):
    def scene(a, b):
        return scene_from_dict(
            {
                "pid": {"p": 300.0 * kp, "d": 14.0 * math.sqrt(kp)},
                "effects": {"gravity": gravity},
                "schedule": {"hold_s": 0.15, "motions_deg": [[6, 6], [a, b]]},
            },
            source="<mirror>",
        )

    runs = []
    with wall_deadline(60.0, "the mirror pair"):
        for a, b in ((th1, th2), (th2, th1)):
            try:
                runs.append(simulate(scene(a, b), integrator="rodas4", rtol=MIRROR_RTOL))
            except SimulationError as e:
                runs.append(e)
    r, m = runs
    if isinstance(r, SimulationError) or isinstance(m, SimulationError):
        # leaving validity is mirrored too: the same quantity at the same time, on the
        # other fingertip
        assert isinstance(r, SimulationError) and isinstance(m, SimulationError), runs
        d1, d2 = r.diagnosis, m.diagnosis
        assert d1.quantity == d2.quantity
        assert {d1.fingertip, d2.fingertip} in ({"right", "left"}, {None})
        assert d1.time_s == pytest.approx(d2.time_s, abs=2e-3)
        return
    atol = MIRROR_RTOL * 1e-3

    def tol(v):
        return 2 * MIRROR_GROWTH * (atol + MIRROR_RTOL * np.max(np.abs(v)))

    x, y, th = (r.column(n) for n in ("x", "y", "theta"))
    np.testing.assert_allclose(m.column("x"), -x, rtol=0, atol=tol(x))
    np.testing.assert_allclose(m.column("theta"), -th, rtol=0, atol=tol(th))
    np.testing.assert_allclose(m.column("y"), y, rtol=0, atol=tol(y))
    np.testing.assert_allclose(
        m.column("theta1"), r.column("theta2"), rtol=0, atol=tol(r.column("theta2"))
    )
    # and it is not trivially symmetric: the object did move sideways where th1 != th2
    if abs(th1 - th2) > 1.0:
        assert np.max(np.abs(x)) > 1e-4


# ----------------------------------------------------------------------------- 3. energy
#: Sampled at 20 kHz from rodas4's continuous extension (rtol 1e-8); the pad rates
#: d(dn)/dt, d(dt)/dt by central differences within the window, integrals by the
#: trapezoid rule: both O(h^2) with h = 50 us on the settled parts, where the state moves
#: on the PID's slow time scale.  Measured relative residual |W - dE - D| / (|W| + |dE| + D)
#: on the pinned examples' motions: 5.8e-8 to 1.3e-7 (measured); the bound 1e-5 leaves a
#: margin of ~80x above the largest. Dropping the tangential dissipation (the smallest
#: term: 2.5e-5 of the scale on the first pinned motion) fails it (planted once).
#: (Over whole motions, through the set-point steps, the same sums close to 1-2 %: the
#: Baumgarte terms do work while the constraints are violated and 20 kHz does not resolve
#: the 1/alpha = 50 us transients -- not a property worth asserting tighter.)
ENERGY_RATE_HZ = 2e4
ENERGY_REL = 1e-5
ENERGY_EXAMPLES = 12
#: (th1, th2, kp, ki, c, gravity) whose two motions both settle within the 0.5 s hold
#: (measured: rodas4, rtol 1e-8), pinned as @example so that the balance is checked on
#: settled parts whatever hypothesis draws; relative residuals measured on their motions:
#: (5.97e-8, 6.88e-8), (5.75e-8, 8.10e-8), (1.04e-7, 8.19e-8), (1.27e-7, 1.11e-7).
SETTLING = (
    (10.0, 10.0, 1.0, 0.1, 1.0, False),
    (12.0, 4.0, 1.0, 0.1, 1.0, True),
    (-5.0, 8.0, 2.0, 5.0, 0.5, False),
    (8.0, 12.0, 2.5, 8.0, 0.4, True),
)


def _stopped_where_the_model_stops(d) -> bool:
    """A validity exit, or the singular release (release_under_gravity.yaml)."""
    return d.quantity in NAMED - {"integrator"} or (
        d.quantity == "integrator" and d.fingertip is not None and "about to open" in d.message
    )


def test_pid_work_equals_energy_change_plus_dissipation_on_the_settled_parts():
    checked = []

    def pinned(f):
        for th1, th2, kp, ki, c, gravity in reversed(SETTLING):
            f = example(th1=th1, th2=th2, kp=kp, ki=ki, c=c, gravity=gravity)(f)
        return f

    @settings(max_examples=ENERGY_EXAMPLES, **SETTINGS)
    @given(
        th1=_scaled(-10.0, 16.0),
        th2=_scaled(-10.0, 16.0),
        kp=_scaled(0.5, 3.0),
        ki=_scaled(0.0, 10.0),
        c=_scaled(0.3, 2.0),
        gravity=st.booleans(),
    )
    @pinned
    def one(th1, th2, kp, ki, c, gravity):
        # both fingers released to ~0 deg open the grasp: nothing settles, and rodas4 crawls
        # to its step limit at the opening contact (measured: 26 s of CPU for (1.7e-7 rad,
        # ~0) -- past the wall deadline on a loaded machine); the release has its own scene
        assume(abs(th1) + abs(th2) >= 2.0)
        scene = scene_from_dict(
            {
                "gripper": {"c_n": 300.0 * c, "c_t": 300.0 * c},
                "pid": {"p": 300.0 * kp, "d": 14.0 * math.sqrt(kp), "i": ki},
                "effects": {"gravity": gravity},
                "schedule": {"hold_s": 0.5, "motions_deg": [[6, 6], [th1, th2]]},
            },
            source="<energy>",
        )
        with wall_deadline(60.0, "the energy run"):
            try:
                r = simulate(scene, integrator="rodas4", rtol=1e-8, sample_rate_hz=ENERGY_RATE_HZ)
            except SimulationError as e:
                assert _stopped_where_the_model_stops(e.diagnosis), e.diagnosis
                return
        p = scene.gripper
        t = r.column("t")
        for mo in r.motions:
            if not mo.settled:  # e.g. released to ~0 deg: the joints still creep
                continue
            s = (t >= mo.t_start_s + mo.settle_time_s - 1e-12) & (t <= mo.t_end_s + 1e-12)
            ts = t[s]

            def rate(name):
                return np.gradient(r.column(name)[s], ts)

            power = (
                r.column("u1")[s] * r.column("theta1d")[s]
                + r.column("u2")[s] * r.column("theta2d")[s]
            )
            diss = p.c_n * (rate("dn1") ** 2 + rate("dn2") ** 2) + p.c_t * (
                rate("dt1") ** 2 + rate("dt2") ** 2
            )
            energy = (r.column("T") + r.column("U"))[s]
            W, D, dE = np.trapezoid(power, ts), np.trapezoid(diss, ts), energy[-1] - energy[0]
            scale = abs(W) + abs(dE) + D
            assert abs(W - dE - D) <= ENERGY_REL * scale + 1e-13, (mo.index, W, dE, D)
            checked.append((th1, th2, kp, ki, c, gravity, mo.index))

    one()
    # not vacuous, whatever is drawn: both motions of every pinned example were checked
    # (the explicit examples run first, in order; the drawn ones add to them)
    pinned_checked = [k[:6] for k in checked[: 2 * len(SETTLING)]]
    assert pinned_checked == [e for e in SETTLING for _ in (1, 2)], checked
