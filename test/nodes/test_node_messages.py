"""The messages and files the nodes added (no processes): limits, controller state,
diagnostics, markers, sequences."""

from __future__ import annotations

import math

import numpy as np
import pytest
from deps import require  # noqa: E402

require('rclpy')

from soft_gripper.core.drawing import deformed_fingertip_outline  # noqa: E402
from soft_gripper.nodes import messages as m  # noqa: E402

JOINTS = ['right_finger_joint', 'left_finger_joint']


def test_check_within_names_joint_value_and_limit():
    np.testing.assert_array_equal(m.check_within([0.1, -0.2], [-1, -1], [1, 1], 'ref'), [0.1, -0.2])
    with pytest.raises(
        ValueError,
        match=r"ref: 1.5 rad for left_finger_joint is outside "
        r"\[-1.0, 1.0\] rad",
    ):
        m.check_within([0.0, 1.5], [-1, -1], [1, 1], 'ref', JOINTS, ' rad')


def test_controller_state_round_trip():
    msg = m.controller_state(
        JOINTS, [0.1, 0.2], [0.09, 0.19], [0.0, 0.1], [-0.01, -0.01], [3.0, 3.0]
    )
    assert msg.layout.dim[0].size == 2 and msg.layout.dim[1].size == 5
    d = m.controller_state_to_arrays(msg)
    assert d['joint_names'] == JOINTS
    np.testing.assert_array_equal(d['reference'], [0.1, 0.2])
    np.testing.assert_array_equal(d['output'], [3.0, 3.0])
    assert list(d) == [*m.CONTROLLER_STATE_FIELDS, 'joint_names']


def test_diagnostic_array_values():
    arr = m.diagnostic_array(1.0, 'sim: loop', 'sim', 1, 'overruns', {'rtf': 0.5, 'n': 3})
    assert arr.status[0].level == bytes([1])
    assert m.diagnostic_values(arr) == {'rtf': '0.5', 'n': '3'}


def test_deformed_fingertip_is_flattened_on_the_face():
    # a disc of radius 2 at x = 1 pressed against the face x = 0 (object on x < 0)
    pts = deformed_fingertip_outline((1.0, 0.0), 2.0, (0.0, 0.0), (1.0, 0.0), n=200)
    assert pts[:, 0].min() == pytest.approx(0.0)
    assert np.all(pts[:, 0] >= -1e-12)
    assert np.all(np.hypot(pts[:, 0] - 1.0, pts[:, 1]) <= 2.0 + 1e-12)


def test_gripper_markers_at_the_initial_grasp():
    from soft_gripper.core.params import GripperParams

    p = GripperParams()
    q = [0.0, p.L, 0.0, 0.1, 0.1, 0.0, 0.0, 0.0, 0.0]  # fingers pressed in
    arr = m.gripper_markers(2.0, 'gripper_base', p, q)
    assert [mk.id for mk in arr.markers] == [0, 1, 2, 3, 4]
    right_tip = np.array([[pt.x, pt.y] for pt in arr.markers[2].points])
    # flattened against the right face at x = W_obj/2, never inside the object
    assert right_tip[:, 0].min() == pytest.approx(p.W_obj / 2)
    assert arr.markers[4].scale.x == p.W_obj
    with pytest.raises(ValueError, match='non-finite'):
        m.gripper_markers(2.0, 'gripper_base', p, [math.nan] + q[1:])


def test_sequence_files(tmp_path):
    from soft_gripper.io.sequence_files import SequenceError, load_sequence

    s = load_sequence()
    assert len(s.motions_rad) == 8 and s.holds_s == (1.0,) * 8
    assert s.motions_rad[1] == pytest.approx((math.radians(20), math.radians(-10)))
    assert load_sequence(hold_s=0.25).duration_s == pytest.approx(2.0)
    bad = tmp_path / 'bad.yaml'
    bad.write_text('motions_deg:\n  - [1, .nan]\n')
    with pytest.raises(SequenceError, match=r'bad.yaml: motions_deg\[0\] = nan'):
        load_sequence(bad)
    bad.write_text('motions_deg:\n  - [1, 2, 3]\n')
    with pytest.raises(SequenceError, match='must be a pair'):
        load_sequence(bad)
    with pytest.raises(FileNotFoundError, match='known: table2'):
        load_sequence('no_such_sequence')
