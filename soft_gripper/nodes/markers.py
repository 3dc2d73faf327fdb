"""RViz markers of the gripper: ``visualization_msgs/msg/MarkerArray`` from the core's drawing.

The geometry is ROS-free (:func:`soft_gripper.core.drawing.gripper_drawing`, also drawn
by the plots); this module only turns it into markers. :mod:`.messages` re-exports
:func:`gripper_markers`.
"""

from __future__ import annotations

import math

from .messages import Stamp, _finite_vector, to_time_msg

__all__ = ['gripper_markers']


def _point(x: float, y: float):
    from geometry_msgs.msg import Point

    return Point(x=float(x), y=float(y), z=0.0)


def gripper_markers(
    stamp: Stamp, frame_id: str, params, q, *, object_height: float = 0.06, ns: str = 'soft_gripper'
):
    """``visualization_msgs/msg/MarkerArray`` of both fingers, both fingertips and the object.

    The geometry is :func:`soft_gripper.core.drawing.gripper_drawing`; this
    only converts it into markers.

    Parameters
    ----------
    stamp, frame_id
        Header of every marker.
    params : soft_gripper.core.params.GripperParams
        Geometry (L, d_fi, W_fi, a, W_obj).
    q : array_like, shape (9,)
        Full coordinates ``x, y, theta, theta1, theta2, dn1, dn2, dt1, dt2``.
    object_height : float
        Drawn height of the object, m (the model is planar; this is only
        for display).

    Returns
    -------
    visualization_msgs.msg.MarkerArray
        ids 0/1: fingers (LINE_STRIP pivot → plate → fingertip centre);
        2/3: fingertips (LINE_STRIP, flattened where the object presses);
        4: the object (CUBE, ``W_obj`` wide). Right finger first.
    """
    from visualization_msgs.msg import Marker, MarkerArray

    from ..core.drawing import gripper_drawing

    q = _finite_vector(q, 'markers.q', 9)
    d = gripper_drawing(params, q)
    header_stamp = to_time_msg(stamp)
    out = MarkerArray()

    def marker(mid, mtype, rgba, width=0.003):
        mk = Marker()
        mk.header.stamp = header_stamp
        mk.header.frame_id = str(frame_id)
        mk.ns = ns
        mk.id = mid
        mk.type = mtype
        mk.action = Marker.ADD
        mk.pose.orientation.w = 1.0
        mk.scale.x = width
        mk.color.r, mk.color.g, mk.color.b, mk.color.a = rgba
        return mk

    for mid, line in enumerate(d.fingers):
        mk = marker(mid, Marker.LINE_STRIP, (0.3, 0.3, 0.35, 1.0), 0.006)
        mk.points = [_point(px, py) for px, py in line]
        out.markers.append(mk)
    for mid, outline in enumerate(d.fingertips, start=2):
        mk = marker(mid, Marker.LINE_STRIP, (0.9, 0.5, 0.1, 1.0), 0.002)
        mk.points = [_point(px, py) for px, py in outline]
        out.markers.append(mk)
    x, y, th = d.object_pose
    mk = marker(4, Marker.CUBE, (0.2, 0.5, 0.9, 0.8))
    mk.pose.position.x, mk.pose.position.y = float(x), float(y)
    mk.pose.orientation.z, mk.pose.orientation.w = math.sin(0.5 * th), math.cos(0.5 * th)
    mk.scale.x, mk.scale.y, mk.scale.z = float(d.object_width), float(object_height), 0.01
    out.markers.append(mk)
    return out
