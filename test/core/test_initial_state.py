"""Initial states: the undeformed contact of each scene's own geometry, and the held grasp."""

from __future__ import annotations

import math

import numpy as np
import pytest

from soft_gripper.core.equilibrium import EquilibriumSolver
from soft_gripper.core.kinematics import DN1, DN2, DT1, DT2, TH, TH1, TH2, X, Y, constraints
from soft_gripper.core.params import GripperParams
from soft_gripper.core.scene import SceneError, scene_from_dict, undeformed_contact


def test_table1_contact_is_fig9a():
    # Table I: W_fi − d_fi = 44.5 mm = a + W_obj/2, so the fingers touch upright (θc = 0)
    # with the object's centre level with the fingertip centres (y = L)
    th, y = undeformed_contact(GripperParams())
    assert th == pytest.approx(0.0, abs=1e-15)
    assert y == pytest.approx(0.0762, abs=1e-15)
    s = scene_from_dict({})
    assert s.initial_pose == pytest.approx((0.0, 0.0762, 0.0))


@pytest.mark.parametrize(
    'gripper', [{'a': 0.018}, {'a': 0.022}, {'W_fi': 0.05}, {'W_obj': 0.047, 'L': 0.09}]
)
def test_default_start_touches_without_deformation_for_any_geometry(gripper):
    """Only the geometry is changed: the default start is that geometry's first contact."""
    s = scene_from_dict({'gripper': gripper})
    q = s.initial_q()
    assert q[TH1] == q[TH2] and q[X] == 0.0 and q[TH] == 0.0
    # independently: the holonomic constraints (M3) with zero deformation vanish there
    qq = q.copy()
    qq[DN1] = qq[DN2] = 0.0
    C, _, _, _ = constraints(s.gripper, qq, [0.0] * 9)
    assert abs(C[0]) < 1e-15 and abs(C[1]) < 1e-15
    assert abs(q[DN1]) < 1e-15 and abs(q[DN2]) < 1e-15
    # and the fingertip centres are level with the object's centre
    p = s.gripper
    assert q[Y] == pytest.approx(p.L * math.cos(q[TH1]) - p.d_fi * math.sin(q[TH1]), abs=1e-15)


def test_unreachable_geometry_is_refused_naming_the_gripper():
    with pytest.raises(SceneError) as e:
        scene_from_dict({'gripper': {'W_fi': 0.2}}, source='wide.yaml')
    assert 'wide.yaml: gripper' in str(e.value) and 'no joint angle' in str(e.value)


def test_grasp_start_is_the_static_equilibrium_at_the_first_set_point():
    s = scene_from_dict({'initial_state': 'grasp'})
    th1, th2 = s.motions[0].theta_d
    q = s.initial_q()
    r = EquilibriumSolver(s.gripper, s.effects, s.kappa()).solve(th1, th2)
    assert r.is_grasp
    np.testing.assert_allclose([q[X], q[Y], q[TH]], r.pose, atol=1e-12)
    np.testing.assert_allclose([q[DN1], q[DN2]], r.dn, atol=1e-12)
    np.testing.assert_allclose([q[DT1], q[DT2]], r.dt, atol=1e-12)
    assert (q[TH1], q[TH2]) == (th1, th2)
    assert q[DN1] > 1e-3 and q[DN2] > 1e-3  # pressed in: held, not touching
    # κ stays the contact state's: the rolling constraints hold at the grasp
    C, _, _, _ = constraints(s.gripper, q, [0.0] * 9, s.kappa())
    assert np.max(np.abs(C)) < 1e-12


def test_grasp_start_is_at_rest_with_the_fingers_held_there():
    """Prescribed fingers held at the grasp angles: it is the static equilibrium, so the
    dynamics (M11-M13, a different code path from the equilibrium's Newton) give zero
    acceleration to the object and the deformations there."""
    from soft_gripper.core.dynamics import Inputs, PinchSystem

    s = scene_from_dict(
        {
            'initial_state': {'grasp_deg': [20, -10]},
            'effects': {'finger_dynamics': False, 'controller': 'none'},
            'schedule': {'motions_deg': [[20, -10]]},
        }
    )
    system = PinchSystem(s.gripper, s.effects, s.pid, s.kappa())
    y = system.state_from_full(s.initial_q())
    ev = system.evaluate(0.0, y, Inputs(joint_motion=s.joint_motion))
    # gravity alone would give 9.81 m/s²; the equilibrium's residual is ~1e-9 N
    assert np.max(np.abs(np.asarray(ev.qdd)[[X, Y, TH, DN1, DN2, DT1, DT2]])) < 1e-6
    assert np.max(np.abs(ev.qd)) == 0.0


def test_grasp_beyond_the_fold_is_refused_with_the_reason():
    with pytest.raises(SceneError) as e:
        scene_from_dict({'initial_state': {'grasp_deg': [-15, 25]}}, source='s.yaml')
    assert 's.yaml: initial_state' in str(e.value) and 'no stable grasp' in str(e.value)
    with pytest.raises(SceneError) as e:
        scene_from_dict({'initial_state': {'grasp_deg': [6, 6], 'x': 0.0}})
    assert 'grasp_deg' in str(e.value)
