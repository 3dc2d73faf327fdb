"""Every failure is a diagnosis (issue 12): integrator failures, tension, empty scene files.

* An integrator that fails mid-run (scipy's BDF on a high-gain grasp: its step size
  underflows; a trial state beyond validity making the Newton matrix non-finite) stops
  the run with a diagnosis naming the integrator, the time, what went non-finite and
  the integrators to try -- exit code 1, never a numpy message, never exit 2.
* A normal force below -tolerance for longer than the scene's tension policy allows is
  flagged per motion (``warn``, the default) or stops the run (``stop``).  Table II
  motion 7 is the case that went unreported: the right fingertip pulls with ~-10 N for
  ~1.2 ms after the step to (-15, 25) deg.
* An empty scene file is refused, not run as Table II.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import yaml
from scipy.integrate import BDF

from soft_gripper import cli
from soft_gripper.core import integrators
from soft_gripper.core.scene import SceneError, scene_from_dict
from soft_gripper.core.simulation import simulate
from soft_gripper.core.validity import (
    SimulationError,
    TensionPolicy,
    suitable_integrators,
    tension_event,
)
from soft_gripper.io.scene_files import load_scene

#: A valid PID grasp (6 deg, then a step to (12.12, -13.29) deg) with K_P x62, K_D x4.2,
#: found by a random search over gains: scipy's BDF (rtol 1e-6, analytic Jacobian) fails at
#: t = 0.2753 s, its step size below the spacing of floating-point numbers (measured), where
#: the right fingertip's d_n has come down to 0 under load -- the singular release of
#: config/scenes/hard/release_under_gravity.yaml.
HIGH_GAIN = {
    "pid": {"p": 18757.9, "d": 58.88, "i": 0.024},
    "schedule": {"hold_s": 0.2, "motions_deg": [[6, 6], [12.12, -13.29]]},
}


def _cli(monkeypatch, capsys, *argv):
    rc = cli.main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


# ----------------------------------------------------------------------------- integrator
def test_bdf_failing_mid_run_is_a_diagnosis_naming_the_integrator_and_the_cause():
    scene = scene_from_dict(HIGH_GAIN, source="<high gain>")
    with pytest.raises(SimulationError) as ei:
        simulate(scene, integrator="bdf", rtol=1e-6, jacobian=True)
    d = ei.value.diagnosis
    assert not isinstance(ei.value, ValueError)  # not "bad input"
    assert d.quantity == "integrator" and d.fingertip == "right"
    assert 0.2 < d.time_s < 0.4  # mid-run, in the second motion
    assert f"integrator bdf failed at t = {d.time_s:.6f} s" in d.message
    assert "about to open" in d.message and "singular" in d.message
    assert "Required step size" not in d.message  # scipy's wording is translated
    # the partial result holds the samples up to the failure, all finite
    assert ei.value.partial.sim_time_s == pytest.approx(d.time_s, abs=2e-3)
    assert np.all(np.isfinite(ei.value.partial.samples))


class _BDFWithNonFiniteNewtonMatrix(BDF):
    """scipy's BDF as it fails when a trial state lies beyond validity.

    There the closed forms (M5) give NaN, the finite-difference Jacobian is NaN and
    ``scipy.linalg.lu_factor`` (check_finite) raises this ValueError from inside
    ``step()`` -- what the user saw as ``array must not contain infs or NaNs``, exit 2.
    The fault is injected after 5 ms (a fixture, not product code): the right-hand side
    is evaluated at a trial state with a non-finite deformation first, as BDF does.
    """

    def _step_impl(self):
        if self.t > 5e-3:
            bad = np.array(self.y, float)
            bad[5] = np.nan  # dn1 of the trial state
            self.fun(self.t, bad)
            raise ValueError("array must not contain infs or NaNs")
        return super()._step_impl()


def test_cli_integrator_exception_exits_1_with_a_diagnosis_not_a_numpy_message(
    monkeypatch, capsys, tmp_path
):
    monkeypatch.setitem(
        integrators.INTEGRATORS,
        "bdf",
        dataclasses.replace(
            integrators.INTEGRATORS["bdf"], factory=lambda: _BDFWithNonFiniteNewtonMatrix
        ),
    )
    scene = tmp_path / "pid.yaml"
    scene.write_text(
        yaml.safe_dump(
            {
                "name": "pid",
                "pid": {"p": 600.0, "d": 20.0},
                "schedule": {"hold_s": 0.02, "motions_deg": [[6, 6]]},
            }
        )
    )
    with _no_warnings():
        rc, out, err = _cli(monkeypatch, capsys, "simulate", str(scene), "--integrator", "bdf")
    assert rc == cli.EXIT_INVALID, err  # a diagnosis, not bad input (2)
    assert "integrator bdf failed at t = 0.005" in err
    assert "non-finite" in err and "dn1" in err  # what went non-finite
    assert "radau" in err and "rodas4" in err  # what to try
    assert "numerical failure" in err  # not a release: y is fine there
    assert "array must not contain" not in err and "Traceback" not in err
    assert out == ""
    rc, out, err = _cli(
        monkeypatch, capsys, "simulate", str(scene), "--integrator", "bdf", "--json"
    )
    assert rc == cli.EXIT_INVALID
    d = json.loads(out)["diagnosis"]
    assert d["quantity"] == "integrator" and 0.005 < d["time_s"] < 0.006


class _no_warnings:
    """No warning (scipy's overflow RuntimeWarning) may reach the user."""

    def __enter__(self):
        import warnings

        self._cm = warnings.catch_warnings(record=True)
        self.log = self._cm.__enter__()
        warnings.simplefilter("always")
        return self

    def __exit__(self, *exc):
        self._cm.__exit__(*exc)
        assert not [w for w in self.log if issubclass(w.category, RuntimeWarning)], [
            str(w.message) for w in self.log
        ]


def test_suitable_integrators_exclude_the_failed_one():
    assert suitable_integrators("bdf") == ("rodas4", "radau", "lsoda")
    assert suitable_integrators("radau") == ("rodas4", "lsoda", "bdf")


# ----------------------------------------------------------------------------- tension
def test_tension_event_counts_consecutive_samples_against_the_stated_time():
    # independent of any run: a synthetic force record at 1 kHz
    t = np.arange(10) * 1e-3
    lam = np.full((10, 2), 5.0)
    lam[3, 1] = -2.0  # 1 ms below -0.1 N (left)
    pol = TensionPolicy(tolerance_N=0.1, min_duration_s=0.5e-3)
    ev = tension_event(t, lam, pol, 1e-3)
    assert (ev.fingertip, ev.duration_s, ev.min_force_N, ev.t_start_s) == (
        "left",
        pytest.approx(1e-3),
        -2.0,
        pytest.approx(3e-3),
    )
    # the same 1 ms is not longer than 1.5 ms; within the tolerance it does not count
    assert tension_event(t, lam, TensionPolicy(min_duration_s=1.5e-3), 1e-3) is None
    lam[3, 1] = -0.05
    assert tension_event(t, lam, pol, 1e-3) is None
    lam[4:7, 0] = -1.0  # 3 ms (right): reported after 1 ms
    ev = tension_event(t, lam, TensionPolicy(min_duration_s=1.5e-3), 1e-3)
    assert ev.fingertip == "right" and ev.t_report_s == pytest.approx(5e-3)
    assert ev.duration_s == pytest.approx(3e-3)


@pytest.fixture(scope="module")
def table2_run():
    return simulate(load_scene("table2"))


def test_table2_motion_7_is_flagged_for_tension_and_no_other(table2_run):
    r = table2_run
    flagged = [m.index for m in r.motions if m.tension]
    assert flagged == [7]
    m7 = r.motions[6]
    assert m7.tension_fingertip == "right" and m7.min_normal_force < -1.0
    # the flag agrees with the sample table itself: samples of motion 7 with λ1H < -0.1 N
    t, lam = r.column("t"), r.column("lam1H")
    sel = (t > m7.t_start_s) & (t <= m7.t_end_s)
    assert np.count_nonzero(lam[sel] < -0.1) * 1e-3 == pytest.approx(m7.tension_duration_s)
    assert m7.to_json()["tension"] is True and r.motions[0].to_json()["tension"] is False


def test_cli_shows_tension_in_the_table_json_and_stderr(monkeypatch, capsys):
    rc, out, err = _cli(monkeypatch, capsys, "simulate", "table2")
    assert rc == cli.EXIT_OK  # policy warn: the run goes on
    row7 = [ln for ln in out.splitlines() if ln.split()[:1] == ["7"]][0]
    assert "right 1 ms" in row7
    assert "warning: motion 7: the right fingertip pulls on the object" in err
    rc, out, err = _cli(monkeypatch, capsys, "simulate", "table2", "--json")
    flags = [m["tension"] for m in json.loads(out)["motions"]]
    assert flags == [False] * 6 + [True, False]


def test_tension_policy_stop_ends_the_run_with_a_diagnosis(monkeypatch, capsys, tmp_path):
    with open(load_scene("table2").source) as f:
        data = yaml.safe_load(f)
    data["validity"] = {"tension": {"policy": "stop"}}
    p = tmp_path / "t2stop.yaml"
    p.write_text(yaml.safe_dump(data))
    scene = load_scene(p)
    with pytest.raises(SimulationError) as ei:
        simulate(scene)
    d = ei.value.diagnosis
    assert (d.quantity, d.fingertip) == ("tension", "right")
    assert d.time_s == pytest.approx(6.001, abs=1e-9)  # the first sample after the step
    assert d.value < -1.0 and d.limit == -0.1
    part = ei.value.partial
    assert part.sim_time_s == pytest.approx(d.time_s) and len(part.motions) == 7
    rc, out, err = _cli(monkeypatch, capsys, "simulate", str(p), "--json")
    assert rc == cli.EXIT_INVALID
    assert json.loads(out)["diagnosis"]["quantity"] == "tension"


@pytest.mark.parametrize(
    "bad,key",
    [
        ({"policy": "ignore"}, "validity.tension.policy"),
        ({"tolerance_N": 0.0}, "validity.tension.tolerance_N"),
        ({"min_duration_s": -1}, "validity.tension.min_duration_s"),
        ({"typo": 1}, "validity.tension.typo"),
    ],
)
def test_bad_tension_policy_is_refused_naming_the_key(bad, key):
    with pytest.raises(SceneError) as ei:
        scene_from_dict({"validity": {"tension": bad}}, source="s.yaml")
    assert ei.value.key == key


# ----------------------------------------------------------------------------- empty file
@pytest.mark.parametrize("text", ["", "# only a comment\n", "{}\n"])
def test_an_empty_scene_file_is_refused_not_run_as_table2(tmp_path, text, monkeypatch, capsys):
    p = tmp_path / "empty.yaml"
    p.write_text(text)
    with pytest.raises(SceneError, match="empty.yaml.*empty"):
        load_scene(p)
    rc, out, err = _cli(monkeypatch, capsys, "simulate", str(p))
    assert rc == cli.EXIT_USAGE and "empty" in err and out == ""
