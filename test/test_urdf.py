"""The robot description (``soft_gripper.description``, ``urdf/soft_gripper.urdf``).

The URDF is parsed by a third-party parser (yourdfpy), whose forward
kinematics is compared with the core's fingertip centres (docs/model.md M1): two
independent computations of the same points. The geometry is checked on the
default scene and on a scene with every length changed, so that a number
typed into the generator instead of read from the scene would fail.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from deps import require

from soft_gripper.core.kinematics import fingertip_centres
from soft_gripper.description import (
    HEMISPHERE_MESH,
    HEMISPHERE_URI,
    JOINT_NAMES,
    OBJECT_HEIGHT,
    OBJECT_JOINT_NAMES,
    hemisphere_stl,
    scene_urdf,
)
from soft_gripper.io.scene_files import load_scene, resolve_scene_path

yourdfpy = require('yourdfpy')

REPO = Path(__file__).resolve().parent.parent
COMMITTED = REPO / 'urdf' / 'soft_gripper.urdf'

#: every length of Table I changed (and still touching at zero angles:
#: W_fi − d_fi = W_obj/2 + a = 45 mm), and asymmetric joint limits
OTHER_GEOMETRY = {'L': 0.09, 'd_fi': 0.005, 'W_fi': 0.05, 'W_obj': 0.06, 'a': 0.015}
OTHER_LIMITS_DEG = [-20.0, 35.0]


@pytest.fixture(scope='module')
def other_scene_path(tmp_path_factory):
    data = yaml.safe_load(resolve_scene_path('table2').read_text())
    data['name'] = 'other_geometry'
    data['gripper'].update(OTHER_GEOMETRY)
    data['joint_limits_deg'] = OTHER_LIMITS_DEG
    data['initial_state']['y'] = OTHER_GEOMETRY['L']
    data['schedule']['motions_deg'] = [[5, 5]]
    path = tmp_path_factory.mktemp('scene') / 'other_geometry.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def _parse(text: str, tmp_path: Path) -> 'yourdfpy.URDF':
    f = tmp_path / 'robot.urdf'
    f.write_text(text)
    return yourdfpy.URDF.load(str(f), build_scene_graph=True, load_meshes=False)


def test_committed_urdf_is_the_generators_output_for_the_default_scene():
    assert COMMITTED.read_text() == scene_urdf('table2'), (
        'urdf/soft_gripper.urdf is stale: soft-gripper urdf table2 --out urdf/soft_gripper.urdf'
    )


def test_committed_mesh_is_the_generators_unit_hemisphere():
    assert (REPO / HEMISPHERE_MESH).read_text() == hemisphere_stl(), (
        f'{HEMISPHERE_MESH} is stale: soft-gripper urdf --mesh {HEMISPHERE_MESH}'
    )
    assert HEMISPHERE_URI == 'package://soft_gripper/' + HEMISPHERE_MESH


def _stl_triangles(text: str) -> np.ndarray:
    """(n, 3, 3) vertices and the (n, 3) normals of an ASCII STL."""
    rows = [line.split() for line in text.splitlines()]
    normals = np.array([[float(v) for v in r[2:]] for r in rows if r[:2] == ['facet', 'normal']])
    verts = np.array([[float(v) for v in r[1:]] for r in rows if r[:1] == ['vertex']])
    return verts.reshape(-1, 3, 3), normals


def test_the_mesh_is_a_closed_outward_unit_hemisphere():
    tris, normals = _stl_triangles(hemisphere_stl())
    pts = tris.reshape(-1, 3)
    radius = np.linalg.norm(pts, axis=1)
    assert pts[:, 2].min() == 0.0 and radius.max() <= 1.0 + 1e-6
    on_dome = radius > 1e-9
    np.testing.assert_allclose(radius[on_dome], 1.0, atol=1e-6)  # all but the centre
    # closed and consistently oriented: every directed edge once, its reverse once
    edges = {}
    for t in np.round(tris, 6):
        for k in range(3):
            e = (tuple(t[k]), tuple(t[(k + 1) % 3]))
            edges[e] = edges.get(e, 0) + 1
    assert set(edges.values()) == {1} and all((b, a) in edges for a, b in edges)
    # outward: positive enclosed volume (divergence theorem), close to 2π/3 for this
    # inscribed polyhedron; the stored normals agree with the winding
    volume = np.einsum('ij,ij->i', tris[:, 0], np.cross(tris[:, 1], tris[:, 2])).sum() / 6.0
    assert 0.9 * 2.0 * math.pi / 3.0 < volume < 2.0 * math.pi / 3.0
    winding = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    winding /= np.linalg.norm(winding, axis=1)[:, None]
    np.testing.assert_allclose(normals, winding, atol=1e-5)  # vertices rounded to 1e-6


def test_joint_names_are_the_nodes_defaults():
    require('rclpy')
    from soft_gripper.nodes.node_support import DEFAULT_JOINT_NAMES

    assert list(JOINT_NAMES) == list(DEFAULT_JOINT_NAMES)


@pytest.mark.parametrize('which', ['table2', 'other'])
def test_joints_links_and_geometry_match_the_scene(which, other_scene_path, tmp_path):
    source = 'table2' if which == 'table2' else other_scene_path
    scene = load_scene(source)
    p = scene.gripper
    robot = _parse(scene_urdf(source), tmp_path)
    assert robot.validate()
    assert robot.base_link == 'gripper_base'
    assert robot.actuated_joint_names[:2] == list(JOINT_NAMES)
    lo, hi = scene.joint_limits
    if which == 'other':
        assert (math.degrees(lo), math.degrees(hi)) == pytest.approx(OTHER_LIMITS_DEG)
    # right: pivot (+W_fi, 0), turning counter-clockwise (+z) is inward; left: mirrored
    for name, side in zip(JOINT_NAMES, (1.0, -1.0)):
        j = robot.joint_map[name]
        assert j.type == 'revolute' and j.parent == 'gripper_base'
        np.testing.assert_array_equal(j.axis, [0.0, 0.0, side])
        np.testing.assert_allclose(
            j.origin,
            np.array([[1, 0, 0, side * p.W_fi], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]),
            atol=0,
        )
        assert (j.limit.lower, j.limit.upper) == (lo, hi)
    for tip, side in (('right_fingertip', 1.0), ('left_fingertip', -1.0)):
        (visual,), (collision,) = robot.link_map[tip].visuals, robot.link_map[tip].collisions
        # the unit hemisphere scaled by a, its dome (+z of the mesh) turned inward
        assert visual.geometry.mesh.filename == HEMISPHERE_URI
        np.testing.assert_array_equal(visual.geometry.mesh.scale, [p.a] * 3)
        np.testing.assert_allclose(visual.origin[:3, :3] @ [0, 0, 1], [-side, 0, 0], atol=1e-15)
        np.testing.assert_array_equal(visual.origin[:3, 3], [0, 0, 0])
        assert collision.geometry.sphere.radius == p.a
    x, y, th = (robot.joint_map[j] for j in OBJECT_JOINT_NAMES)
    assert (x.type, x.parent, list(x.axis)) == ('prismatic', 'gripper_base', [1, 0, 0])
    assert (y.type, y.parent, list(y.axis)) == ('prismatic', x.child, [0, 1, 0])
    assert (th.type, th.parent, list(th.axis), th.child) == (
        'continuous',
        y.child,
        [0, 0, 1],
        'object',
    )
    (box,) = robot.link_map['object'].visuals
    np.testing.assert_allclose(box.geometry.box.size[:2], [p.W_obj, OBJECT_HEIGHT])


@pytest.mark.parametrize('which', ['table2', 'other'])
def test_forward_kinematics_of_the_fingertip_centres_is_the_cores(
    which, other_scene_path, tmp_path
):
    source = 'table2' if which == 'table2' else other_scene_path
    scene = load_scene(source)
    robot = _parse(scene_urdf(source), tmp_path)
    lo, hi = scene.joint_limits
    rng = np.random.default_rng(14)
    for th1, th2 in rng.uniform(lo, hi, size=(50, 2)):
        robot.update_cfg({JOINT_NAMES[0]: th1, JOINT_NAMES[1]: th2})
        o1x, o1y, o2x, o2y = fingertip_centres(scene.gripper, th1, th2)
        for tip, expected in (('right_fingertip', (o1x, o1y)), ('left_fingertip', (o2x, o2y))):
            t = robot.get_transform(tip, 'gripper_base')
            np.testing.assert_allclose(
                t[:3, 3],
                [*expected, 0.0],
                rtol=0,
                atol=1e-12,
                err_msg=f'{tip} at ({th1}, {th2}) rad',
            )


def test_the_object_joints_put_the_object_at_its_pose(tmp_path):
    """The object frame for joint values (x, y, θ) is the planar pose of docs/model.md §1."""
    robot = _parse(scene_urdf('table2'), tmp_path)
    rng = np.random.default_rng(3)
    for x, y, th in zip(
        rng.uniform(-0.02, 0.02, 20), rng.uniform(0.05, 0.1, 20), rng.uniform(-math.pi, math.pi, 20)
    ):
        robot.update_cfg(dict(zip(OBJECT_JOINT_NAMES, (x, y, th))))
        t = robot.get_transform('object', 'gripper_base')
        c, s = math.cos(th), math.sin(th)
        np.testing.assert_allclose(
            t, [[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, 0], [0, 0, 0, 1]], atol=1e-15
        )


def test_positive_angles_move_both_fingertips_inward(tmp_path):
    robot = _parse(scene_urdf('table2'), tmp_path)

    def tips_x(th1, th2):
        robot.update_cfg({JOINT_NAMES[0]: th1, JOINT_NAMES[1]: th2})
        return [
            robot.get_transform(t, 'gripper_base')[0, 3]
            for t in ('right_fingertip', 'left_fingertip')
        ]

    (r0, l0), (r1, l1) = tips_x(0.0, 0.0), tips_x(0.1, 0.1)
    assert r1 < r0 and l1 > l0 and r0 > 0 > l0


def test_bad_joint_limits_are_refused():
    from soft_gripper.core.params import GripperParams
    from soft_gripper.description import urdf

    with pytest.raises(ValueError, match='joint_limits'):
        urdf(GripperParams(), (0.5, -0.5))


def test_cli_writes_the_urdf_and_refuses_an_unknown_scene(tmp_path, capsys):
    from soft_gripper.cli import main

    out = tmp_path / 'r.urdf'
    mesh = tmp_path / 'm.stl'
    assert main(['urdf', '--out', str(out), '--mesh', str(mesh)]) == 0
    assert out.read_text() == scene_urdf('table2') and mesh.read_text() == hemisphere_stl()
    assert main(['urdf', 'no_such_scene']) == 2
    assert "scene 'no_such_scene'" in capsys.readouterr().err
