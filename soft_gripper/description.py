"""The gripper's robot description (URDF), generated from a scene's geometry.

One source of the numbers: the URDF is written from the scene's
:class:`~soft_gripper.core.params.GripperParams` (L, d_fi, W_fi, a, W_obj)
and its ``joint_limits``, never typed a second time. ROS-free (plain XML);
``soft-gripper urdf [SCENE] [--out FILE]`` prints or writes it, and the launch
files pass that command's output to ``robot_state_publisher`` as
``robot_description``. ``urdf/soft_gripper.urdf`` is this module's output for
the default scene (``soft-gripper urdf table2 --out urdf/soft_gripper.urdf``;
a test checks that it is up to date).

Tree (frame ``gripper_base`` of the contract: x right, y up, z out of the plane)::

    gripper_base
    ├ right_finger_joint (revolute, pivot (+W_fi, 0), axis +z) ─ right_finger
    │   └ right_fingertip_joint (fixed, at (−d_fi, L)) ─ right_fingertip
    ├ left_finger_joint (revolute, pivot (−W_fi, 0), axis −z) ─ left_finger
    │   └ left_fingertip_joint (fixed, at (+d_fi, L)) ─ left_fingertip
    └ object_x_joint (prismatic, x) ─ object_x ─ object_y_joint (prismatic, y) ─ object_y
        └ object_theta_joint (continuous, axis +z) ─ object

Positive joint angle = the fingertip moves inward (the right finger turns
counter-clockwise, the left one clockwise), hence the axes ±z. With these
origins the fingertip centres are docs/model.md (M1)::

    O₁ = (W_fi − L sin θ₁ − d_fi cos θ₁,  L cos θ₁ − d_fi sin θ₁)
    O₂ = (−W_fi + L sin θ₂ + d_fi cos θ₂,  L cos θ₂ − d_fi sin θ₂)

Each fingertip is drawn as a hemisphere of radius a: its flat face on the
finger's inner face through Oᵢ, its dome inward (a unit hemisphere mesh,
``urdf/meshes/fingertip_hemisphere.stl`` from :func:`hemisphere_stl`, scaled
by a); its collision shape is the sphere of radius a about Oᵢ.

The object is a free planar body: its three joints ``OBJECT_JOINT_NAMES`` are
the pose (x, y, θ) in ``gripper_base``, driven by no actuator. They are not
on ``/joint_states`` (the contract's topic carries the two fingers):
``object_joint_states`` republishes ``/object_pose/simulated`` as a
JointState of these three joints on ``/object_joint_states``, and a second
``robot_state_publisher`` turns that into the ``object`` frame (a floating
URDF joint would get no transform from ``robot_state_publisher`` at all).
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Sequence
from xml.sax.saxutils import quoteattr

#: Joint names of the contract (docs/interfaces.md), right finger first. The same
#: list as the nodes' default ``joint_names`` (``nodes/node_support.py``),
#: kept here so that this module stays free of rclpy; a test compares the two.
JOINT_NAMES = ('right_finger_joint', 'left_finger_joint')
FRAME_ID = 'gripper_base'
#: The object's planar pose as joints: x (m), y (m), θ (rad) in ``gripper_base``.
OBJECT_JOINT_NAMES = ('object_x_joint', 'object_y_joint', 'object_theta_joint')
#: The prismatic joints' travel, m (display only: URDF needs limits; the model has none).
OBJECT_TRAVEL = 1.0

#: Display-only sizes, m: the model is planar, so depth (z) and the palm and
#: object heights are not in it. The object's drawn height matches the
#: ``~/markers`` cube of ``gripper_sim``.
DEPTH = 0.02
PALM_HEIGHT = 0.01
OBJECT_HEIGHT = 0.06
OBJECT_DEPTH = 0.01

#: URDF requires an effort and a velocity limit on a revolute joint. The model
#: has neither: the effort is the simulator's default ``max_abs_torque``
#: (larger commands are dropped), the velocity is a display value.
EFFORT_LIMIT = 500.0  # N·m
VELOCITY_LIMIT = 10.0  # rad/s

#: The fingertip mesh: a unit hemisphere, flat face in z = 0, dome along +z.
HEMISPHERE_MESH = 'urdf/meshes/fingertip_hemisphere.stl'
HEMISPHERE_URI = 'package://soft_gripper/' + HEMISPHERE_MESH
HEMISPHERE_RINGS, HEMISPHERE_SEGMENTS = 6, 24

_COLOURS = {'frame': '0.3 0.3 0.35 1', 'tip': '0.9 0.5 0.1 1', 'object': '0.2 0.5 0.9 0.8'}


def _f(v: float) -> str:
    """A float exactly as Python prints it (round-trips; no precision lost)."""
    return repr(float(v))


def _xyz(*v: float) -> str:
    return ' '.join(_f(x) for x in v)


def _visual(geometry: str, xyz, colour: str, collision=None, rpy=(0.0, 0.0, 0.0)) -> list:
    """A ``<visual>`` and, if ``collision`` is a geometry, a ``<collision>`` at the origin."""
    out = [
        '    <visual>',
        f'      <origin xyz="{_xyz(*xyz)}" rpy="{_xyz(*rpy)}"/>',
        f'      <geometry>{geometry}</geometry>',
        f'      <material name="{colour}"/>',
        '    </visual>',
    ]
    if collision:
        out += [
            '    <collision>',
            f'      <origin xyz="{_xyz(*xyz)}" rpy="0 0 0"/>',
            f'      <geometry>{collision}</geometry>',
            '    </collision>',
        ]
    return out


def _box(*size: float) -> str:
    return f'<box size="{_xyz(*size)}"/>'


def urdf(
    params,
    joint_limits: Sequence[float] = (-math.radians(30.0), math.radians(30.0)),
    *,
    name: str = 'soft_gripper',
    joint_names: Sequence[str] = JOINT_NAMES,
    frame_id: str = FRAME_ID,
) -> str:
    """The URDF of the gripper and its object, as an XML string.

    Parameters
    ----------
    params : soft_gripper.core.params.GripperParams
        Geometry: ``L``, ``d_fi``, ``W_fi``, ``a``, ``W_obj`` (m).
    joint_limits : (float, float)
        Lower and upper joint angle, rad (positive inward), both joints.
    name, joint_names, frame_id
        Robot name, the two joint names (right first), the root link.

    Returns
    -------
    str
        A URDF document (``<robot>``), ending with a newline.
    """
    lo, hi = (float(v) for v in joint_limits)
    if not lo < hi:
        raise ValueError(f'joint_limits = [{lo}, {hi}] rad: need lower < upper')
    right, left = (str(j) for j in joint_names)
    L, dfi, W, a = params.L, params.d_fi, params.W_fi, params.a
    lines = [
        '<?xml version="1.0"?>',
        '<!-- Generated by soft_gripper.description (soft-gripper urdf) from the scene\'s',
        '     geometry; do not edit: regenerate. -->',
        f'<robot name={quoteattr(name)}>',
    ]
    lines += [f'  <material name="{k}"><color rgba="{v}"/></material>' for k, v in _COLOURS.items()]
    lines += [
        f'  <link name={quoteattr(frame_id)}>',
        *_visual(_box(2.0 * W, PALM_HEIGHT, DEPTH), (0.0, -0.5 * PALM_HEIGHT, 0.0), 'frame'),
        '  </link>',
    ]
    # side = +1 right (pivot +W_fi, axis +z, tip offset −d_fi), −1 left (mirror)
    for side, joint, prefix in ((1.0, right, 'right'), (-1.0, left, 'left')):
        finger, tip = f'{prefix}_finger', f'{prefix}_fingertip'
        lines += [
            f'  <joint name={quoteattr(joint)} type="revolute">',
            f'    <parent link={quoteattr(frame_id)}/>',
            f'    <child link="{finger}"/>',
            f'    <origin xyz="{_xyz(side * W, 0.0, 0.0)}" rpy="0 0 0"/>',
            f'    <axis xyz="0 0 {_f(side)}"/>',
            f'    <limit lower="{_f(lo)}" upper="{_f(hi)}" effort="{_f(EFFORT_LIMIT)}" '
            f'velocity="{_f(VELOCITY_LIMIT)}"/>',
            '  </joint>',
            f'  <link name="{finger}">',
            # the back plate, d_fi thick, from the pivot to the fingertip centre's height
            *_visual(_box(dfi, L, DEPTH), (-side * 0.5 * dfi, 0.5 * L, 0.0), 'frame'),
            '  </link>',
            f'  <joint name="{tip}_joint" type="fixed">',
            f'    <parent link="{finger}"/>',
            f'    <child link="{tip}"/>',
            f'    <origin xyz="{_xyz(-side * dfi, L, 0.0)}" rpy="0 0 0"/>',
            '  </joint>',
            f'  <link name="{tip}">',
            # the mesh's dome (+z) turned inward: to -x on the right, +x on the left
            *_visual(
                f'<mesh filename="{HEMISPHERE_URI}" scale="{_xyz(a, a, a)}"/>',
                (0.0, 0.0, 0.0),
                'tip',
                collision=f'<sphere radius="{_f(a)}"/>',
                rpy=(0.0, -side * 0.5 * math.pi, 0.0),
            ),
            '  </link>',
        ]
    # the object: x and y prismatic, θ continuous, through two massless links
    parent = frame_id
    for joint, child, kind, axis in zip(
        OBJECT_JOINT_NAMES,
        ('object_x', 'object_y', 'object'),
        ('prismatic', 'prismatic', 'continuous'),
        ('1 0 0', '0 1 0', '0 0 1'),
    ):
        lines += [
            f'  <joint name="{joint}" type="{kind}">',
            f'    <parent link={quoteattr(parent)}/>',
            f'    <child link="{child}"/>',
            '    <origin xyz="0 0 0" rpy="0 0 0"/>',
            f'    <axis xyz="{axis}"/>',
        ]
        if kind == 'prismatic':
            lines.append(
                f'    <limit lower="{_f(-OBJECT_TRAVEL)}" upper="{_f(OBJECT_TRAVEL)}" '
                f'effort="0.0" velocity="{_f(VELOCITY_LIMIT)}"/>'
            )
        lines.append('  </joint>')
        if child != 'object':
            lines.append(f'  <link name="{child}"/>')
        parent = child
    lines += [
        '  <link name="object">',
        *_visual(
            _box(params.W_obj, OBJECT_HEIGHT, OBJECT_DEPTH),
            (0.0, 0.0, 0.0),
            'object',
            collision=_box(params.W_obj, OBJECT_HEIGHT, OBJECT_DEPTH),
        ),
        '  </link>',
        '</robot>',
    ]
    return '\n'.join(lines) + '\n'


def hemisphere_stl(rings: int = HEMISPHERE_RINGS, segments: int = HEMISPHERE_SEGMENTS) -> str:
    """The unit hemisphere as an ASCII STL: flat face in z = 0, dome along +z.

    The dome is ``rings`` bands of polar angle from the pole to the equator by
    ``segments`` in azimuth, p = (sin t cos φ, sin t sin φ, cos t); the flat
    face is a fan about the origin. Triangles are counter-clockwise seen from
    outside, normals outward; a closed surface (every edge in two triangles).
    """

    def point(i, j):
        if i == 0:
            return (0.0, 0.0, 1.0)
        t, ph = 0.5 * math.pi * i / rings, 2.0 * math.pi * (j % segments) / segments
        z = 0.0 if i == rings else math.cos(t)
        return (math.sin(t) * math.cos(ph), math.sin(t) * math.sin(ph), z)

    tris = []
    for j in range(segments):
        tris.append((point(0, 0), point(1, j), point(1, j + 1)))
        for i in range(1, rings):
            a, b = point(i, j), point(i, j + 1)
            c, d = point(i + 1, j), point(i + 1, j + 1)
            tris += [(a, c, d), (a, d, b)]
        tris.append(((0.0, 0.0, 0.0), point(rings, j + 1), point(rings, j)))
    lines = ['solid fingertip_hemisphere']
    for p, q, r in tris:
        u = [q[k] - p[k] for k in range(3)]
        v = [r[k] - p[k] for k in range(3)]
        n = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
        norm = math.sqrt(sum(c * c for c in n))
        lines.append('facet normal ' + ' '.join(f'{c / norm:.6f}' for c in n))
        lines.append('outer loop')
        lines += ['vertex ' + ' '.join(f'{c:.6f}' for c in vtx) for vtx in (p, q, r)]
        lines += ['endloop', 'endfacet']
    lines.append('endsolid fingertip_hemisphere')
    return '\n'.join(lines).replace('-0.000000', '0.000000') + '\n'


def scene_urdf(scene=None) -> str:
    """The URDF of a scene (name, YAML path or :class:`Scene`; default ``table2``)."""
    from .core.scene import Scene

    if not isinstance(scene, Scene):
        from .io.scene_files import load_scene

        scene = load_scene(scene)
    return urdf(scene.gripper, scene.joint_limits)


# ---------------------------------------------------------------- command line
def cmd_urdf(args) -> int:
    """``soft-gripper urdf [SCENE] [--out FILE] [--mesh FILE]``: print or write the URDF."""
    from .core.scene import SceneError

    try:
        text = scene_urdf(args.scene)
    except (SceneError, FileNotFoundError) as e:
        print(f'soft-gripper urdf: scene refused: {e}', file=sys.stderr)
        return 2
    if args.mesh:
        with open(args.mesh, 'w', encoding='utf-8') as fh:
            fh.write(hemisphere_stl())
    if args.out:
        with open(args.out, 'w', encoding='utf-8') as fh:
            fh.write(text)
    else:
        sys.stdout.write(text)
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``urdf`` on the ``soft-gripper`` command line."""
    p = subparsers.add_parser('urdf', help='the robot description (URDF) of a scene\'s geometry')
    p.add_argument(
        'scene',
        nargs='?',
        default=None,
        help='scene YAML file or name in config/scenes (default table2)',
    )
    p.add_argument('--out', help='write the URDF to this file instead of standard output')
    p.add_argument(
        '--mesh', metavar='FILE', help=f'also write the fingertip mesh ({HEMISPHERE_MESH}) to FILE'
    )
    p.set_defaults(func=cmd_urdf)
