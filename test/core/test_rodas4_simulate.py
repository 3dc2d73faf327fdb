"""The compiled Rodas4 as a named integrator of :func:`simulate` (issue 4)."""

import dataclasses
import pathlib
import subprocess
import sys

import numpy as np
import pytest
import yaml
from deps import require

from soft_gripper.core.dynamics import Inputs
from soft_gripper.core.integrators import make_integrator
from soft_gripper.core.simulation import SAMPLE_COLUMNS, simulate
from soft_gripper.core.validity import SimulationError
from soft_gripper.io.scene_files import load_scene

require("numba")  # the compiled kernels are what this module tests


def _short(scene, horizon):
    """The scene's first motions, up to ``horizon`` seconds."""
    motions, t = [], 0.0
    for m in scene.motions:
        if t >= horizon - 1e-12:
            break
        motions.append(m)
        t += m.duration_s
    return (
        dataclasses.replace(scene, motions=tuple(motions))
        if isinstance(scene.motions, tuple)
        else dataclasses.replace(scene, motions=motions)
    )


def _evaluated_rows(scene, r, idx):
    """The same rows through the reference PinchSystem.evaluate."""
    system = r.system
    out = []
    starts = scene.motion_starts()
    nq = system.nq
    for row in r.samples[idx]:
        t = row[0]
        m = scene.motions[int(np.searchsorted(starts, t - 1e-9, side="right") - 1)]
        inp = Inputs(theta_d=np.asarray(m.theta_d, float), torque=np.asarray(m.torque, float))
        inp.force, inp.force_point = scene.force_at(t - 1e-9)
        q9, qd9 = row[1:10], np.zeros(9)
        qd9[:5] = row[10:15]
        # recover the integrated state: positions/velocities from the row, PID
        # integrals are not in the samples -> take them from u (u = -p e - d w - i z)
        y = system.state_from_full(q9, qd9)
        if system.nz:
            g = system.gains
            for i, (j, jd) in enumerate(((3, 13), (4, 14))):
                e = row[1 + j] - inp.theta_d[i]
                y[2 * nq + i] = (-g.p * e - g.d * row[jd] - row[17 + i]) / g.i
        ev = system.evaluate(t, y, inp)
        out.append((*ev.u, *ev.lam, *ev.C, *system.energy(t, y, inp)))
    return np.array(out)


@pytest.mark.parametrize(
    "variant", ["parallel", "no_dt", "radial", "external_force", "prescribed", "prescribed_no_dt"]
)
def test_vectorised_sample_columns_match_evaluate(variant):
    from soft_gripper.core import fast
    from soft_gripper.core.simulation import build_system, sample_block

    if variant == "external_force":
        # the external_force scene's push on Table II's PID-held grasp (dynamic fingers)
        push = load_scene("external_force").forces
        scene = load_scene("table2")
        scene = dataclasses.replace(
            scene, forces=push, effects=dataclasses.replace(scene.effects, external_force=True)
        )
    elif variant.startswith("prescribed"):
        # the external_force scene itself: prescribed fingers on their ramp, then the push
        scene = load_scene("external_force")
        if variant == "prescribed_no_dt":
            scene = dataclasses.replace(
                scene, effects=dataclasses.replace(scene.effects, tangential_deformation=False)
            )
    else:
        scene = load_scene("table2")
        if variant == "no_dt":
            scene = dataclasses.replace(
                scene, effects=dataclasses.replace(scene.effects, tangential_deformation=False)
            )
        elif variant == "radial":
            scene = dataclasses.replace(
                scene, effects=dataclasses.replace(scene.effects, fingertip_model="radial")
            )
    system = build_system(scene)
    fp = fast.fast_for(system)
    kern = getattr(fast.kernels(), f"rodas4s_{fp.variant}")
    y = system.state_from_full(scene.initial_q())
    bps = scene.breakpoints()
    checked = 0
    for t0, t1 in list(zip(bps[:-1], bps[1:]))[:3]:
        m = scene.motions[int(np.searchsorted(scene.motion_starts(), t0, side="right") - 1)]
        inp = Inputs(
            theta_d=np.asarray(m.theta_d, float),
            torque=np.asarray(m.torque, float),
            joint_motion=None if scene.effects.finger_dynamics else scene.joint_schedule,
        )
        inp.force, inp.force_point = scene.force_at(t0)
        U, G = fp.vectors(t0, inp)
        ts = np.linspace(t0, t1, 12)[1:]
        Q = fast.ramp_vector(system, t0, inp)
        y, _, Ys, nout, _, _, status = kern(
            t0,
            t1,
            y,
            fp.P,
            U,
            G,
            Q,
            1e-6,
            1e-9,
            1e-5,
            ts,
            10**6,
            np.array([system.params.delta_c, system.params.a]),
        )
        assert status in (0, 3) and (status == 3 or nout == ts.size)
        got = sample_block(system, fp, ts[:nout], Ys[:nout], inp, U, G)
        for k in range(nout):
            ev = system.evaluate(ts[k], Ys[k], inp)
            q, qd = ev.q, ev.qd
            T, Upot = system.energy(ts[k], Ys[k], inp)
            ref = np.array(
                (ts[k], *q, *qd[:5], *inp.theta_d, *ev.u, *ev.lam, *ev.C, *inp.force, T, Upot)
            )
            scale = np.maximum(np.abs(ref), 1e-6)
            np.testing.assert_allclose(
                got[k] / scale,
                ref / scale,
                rtol=0,
                atol=1e-9,
                err_msg=str(list(zip(SAMPLE_COLUMNS, got[k], ref))),
            )
            checked += 1
        if status:
            break
    assert checked >= 11


def test_rodas4_agrees_with_radau_along_the_trajectory_and_reports_counters():
    scene = _short(load_scene("table2"), 3.0)
    a = simulate(scene, integrator="rodas4", rtol=1e-5)
    b = simulate(scene, integrator="radau", rtol=1e-8, jacobian=True)
    assert a.integrator == "rodas4" and a.samples.shape == b.samples.shape
    np.testing.assert_array_equal(a.samples[:, 0], b.samples[:, 0])
    d = np.abs(a.samples - b.samples).max(0)
    col = SAMPLE_COLUMNS.index
    assert max(d[col("x")], d[col("y")]) < 1e-8
    assert d[col("theta")] < 1e-7 and max(d[col("theta1")], d[col("theta2")]) < 1e-7
    assert a.nfev > 0 and a.njev > 0 and a.nlu >= a.njev and a.steps > 0
    assert a.nfev == 6 * (a.nlu)  # six stages per LU, rejected attempts included
    assert [m.index for m in a.motions] == [m.index for m in b.motions]


def test_rodas4_stops_at_the_validity_limit_with_a_diagnosis():
    scene = load_scene("table2")
    scene = dataclasses.replace(
        scene, effects=dataclasses.replace(scene.effects, tangential_deformation=False)
    )
    with pytest.raises(SimulationError) as ei:
        simulate(scene, integrator="rodas4", rtol=1e-5)
    e = ei.value
    assert e.diagnosis.quantity in ("cap_edge_angle", "dn")
    assert e.diagnosis.fingertip in ("right", "left")
    part = e.partial
    assert part.integrator == "rodas4" and len(part.samples) > 0
    assert part.samples[-1, 0] <= e.diagnosis.time_s + 1e-12


def test_rodas4_is_no_odesolver_and_refused_where_one_is_needed():
    with pytest.raises(ValueError, match="simulate"):
        make_integrator("rodas4", lambda t, y: y, 0.0, np.zeros(1), 1.0)
    from soft_gripper.core.hardware import SimulatedGripper

    with pytest.raises(ValueError, match="rodas4"):
        SimulatedGripper(load_scene("table2"), integrator="rodas4")


def test_cli_selects_rodas4(tmp_path):
    p = tmp_path / "short.yaml"
    p.write_text(
        yaml.safe_dump(
            {"name": "short", "schedule": {"hold_s": 0.5, "motions_deg": [[6, 6], [8, 4]]}}
        )
    )
    exe = str(pathlib.Path(sys.executable).parent / "soft-gripper")
    r = subprocess.run(
        [exe, "simulate", str(p), "--json", "--integrator", "rodas4", "--rtol", "1e-4"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    import json

    d = json.loads(r.stdout)
    assert d["integrator"] == "rodas4" and d["nfev"] > 0 and d["settings"]["rtol"] == 1e-4
