"""The gripper as 2-D geometry for display: finger polylines, flattened fingertips, object.

ROS-free; :func:`soft_gripper.nodes.markers.gripper_markers` turns it into
RViz markers, and a plot could draw it the same way.  Frame ``gripper_base``
(docs/model.md §1), metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .kinematics import fingertip_centres


@dataclass(frozen=True)
class GripperDrawing:
    """Polylines of one configuration.

    Attributes
    ----------
    fingers : tuple of two ndarrays, shape (3, 2)
        Right, left: pivot, the finger's axis at L (the back plate's foot),
        fingertip centre.
    fingertips : tuple of two ndarrays, shape (n, 2)
        Right, left outlines, flattened where the object presses
        (:func:`deformed_fingertip_outline`).
    object_pose : (float, float, float)
        Centre (m) and orientation (rad) of the object.
    object_width : float
        ``W_obj``, m.
    """

    fingers: tuple
    fingertips: tuple
    object_pose: tuple
    object_width: float


def deformed_fingertip_outline(
    centre, radius: float, face_point, face_normal, n: int = 48
) -> np.ndarray:
    """Outline of a fingertip flattened against the object's face, shape (n, 2).

    The undeformed fingertip is the disc of ``radius`` about ``centre``; the
    part of it that lies beyond the object's face (the plane through
    ``face_point`` with outward normal ``face_normal``) is projected onto
    the face, which draws the flattened contact patch of docs/model.md (M3).
    """
    c = np.asarray(centre, dtype=np.float64)
    nrm = np.asarray(face_normal, dtype=np.float64)
    fp = np.asarray(face_point, dtype=np.float64)
    phi = np.linspace(0.0, 2.0 * np.pi, n)
    pts = c + radius * np.column_stack([np.cos(phi), np.sin(phi)])
    depth = (pts - fp) @ nrm  # < 0: inside the object
    inside = depth < 0.0
    pts[inside] -= np.outer(depth[inside], nrm)
    return pts


def gripper_drawing(params, q) -> GripperDrawing:
    """The drawing of configuration ``q`` (full coordinates, shape (9,)) for ``params``."""
    x, y, th, th1, th2 = (float(v) for v in q[:5])
    o1x, o1y, o2x, o2y = (float(v) for v in fingertip_centres(params, th1, th2))
    fingers = []
    for sign, th_i, centre in ((1.0, th1, (o1x, o1y)), (-1.0, th2, (o2x, o2y))):
        pivot = (sign * params.W_fi, 0.0)
        axis = (pivot[0] - sign * params.L * math.sin(th_i), params.L * math.cos(th_i))
        fingers.append(np.array([pivot, axis, centre], float))
    e = np.array([math.cos(th), math.sin(th)])
    g = np.array([x, y])
    # the object's faces have outward normals +e (right) and -e (left)
    tips = (
        deformed_fingertip_outline((o1x, o1y), params.a, g + 0.5 * params.W_obj * e, e),
        deformed_fingertip_outline((o2x, o2y), params.a, g - 0.5 * params.W_obj * e, -e),
    )
    return GripperDrawing(tuple(fingers), tips, (x, y, th), float(params.W_obj))
