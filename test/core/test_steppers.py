"""The segment-stepper protocol and the sample table filled by column name."""

import dataclasses

import numpy as np
import pytest

from soft_gripper.core.dynamics import Inputs
from soft_gripper.core.integrators import resolve_settings
from soft_gripper.core.results import SAMPLE_COLUMNS, sample_rows
from soft_gripper.core.simulation import build_system
from soft_gripper.core.steppers import (
    OdeSolverSegments,
    Rodas4Segments,
    SegmentStepper,
    make_stepper,
)
from soft_gripper.io.scene_files import load_scene


@pytest.mark.parametrize("name", ["rodas4", "radau", "rk4"])
def test_every_stepper_follows_the_protocol(name):
    system = build_system(load_scene("table2"))
    st = make_stepper(resolve_settings(name, rtol=1e-6, step_s=1e-5), system)
    assert isinstance(st, SegmentStepper)
    assert isinstance(st, Rodas4Segments if name == "rodas4" else OdeSolverSegments)


def test_sample_rows_put_each_quantity_in_its_named_column():
    # distinct values per quantity: a column taken by a wrong slice shows up as a wrong value
    n = 3
    q = np.arange(9.0)[None, :] + 10 * np.arange(n)[:, None]
    qd = 100 + q
    ev = dataclasses.make_dataclass("Ev", ["q", "qd", "u", "lam", "C", "T", "U"])(
        q,
        qd,
        np.full((n, 2), [201.0, 202.0]),
        np.full((n, 4), [301.0, 302, 303, 304]),
        np.full((n, 4), [401.0, 402, 403, 404]),
        np.full(n, 501.0),
        np.full(n, 502.0),
    )
    inp = Inputs(theta_d=np.array([601.0, 602.0]), force=np.array([701.0, 702.0]))
    rows = sample_rows(np.array([0.1, 0.2, 0.3]), ev, inp)
    col = {c: rows[:, i] for i, c in enumerate(SAMPLE_COLUMNS)}
    assert list(col["t"]) == [0.1, 0.2, 0.3]
    for i, c in enumerate(("x", "y", "theta", "theta1", "theta2", "dn1", "dn2", "dt1", "dt2")):
        assert list(col[c]) == list(q[:, i]), c
    for i, c in enumerate(("xd", "yd", "thetad", "theta1d", "theta2d")):
        assert list(col[c]) == list(qd[:, i]), c
    expected = {
        "u1": 201,
        "u2": 202,
        "lam1H": 301,
        "lam2H": 302,
        "lam1N": 303,
        "lam2N": 304,
        "C1H": 401,
        "C2H": 402,
        "R1": 403,
        "R2": 404,
        "T": 501,
        "U": 502,
        "theta1_ref": 601,
        "theta2_ref": 602,
        "Fx_ext": 701,
        "Fy_ext": 702,
    }
    for c, v in expected.items():
        assert np.all(col[c] == v), c
