"""Scene records ↔ ROS messages, in one place: :class:`~probe_cell.scene.SceneView` →
``visualization_msgs/msg/MarkerArray``, and the cell's messages → scene inputs.

Units: the scene works in µm like the planner; markers are in metres (REP 103) times an
optional magnification ``scale`` (1 = true size). Every marker is in the frame of the tip
poses it was made from (the driver's ``frame_id``, ``world`` by default).

Markers (namespace, id), all with lifetime 0 (they stay until replaced):

=============  ====  ===============  ===============================================
namespace      id    type             content
=============  ====  ===============  ===============================================
``object``     0     TRIANGLE_LIST    object mesh, points in O, pose = object pose;
                                      DELETE while no object is placed
``probes``     1–4   TRIANGLE_LIST    probe k's cone at its tip, world; opaque when
                                      holding, translucent when moving, faint if idle
``tips``       0     SPHERE_LIST      the four tips, probe colours
``caption``    0     TEXT_VIEW_FACING object, step, kind and progress, above the object
=============  ====  ===============  ===============================================
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from geometry_msgs.msg import Point, Pose, PoseArray, PoseStamped
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from probe_cell.scene import PROBE_COLOURS, ProbeRole, SceneView
from probe_common.units import UM_PER_M

__all__ = [
    "SCENE_NAMESPACES",
    "marker_array_from_view",
    "object_pose_um",
    "points_msgs",
    "tips_um",
]

SCENE_NAMESPACES = ("object", "probes", "tips", "caption")

#: Colour of the object (a light brass, as in the review's animation).
OBJECT_RGBA = (0.78, 0.70, 0.48, 1.0)
#: Opacity of a probe cone by role.
ROLE_ALPHA = {ProbeRole.HOLDING: 0.95, ProbeRole.MOVING: 0.6, ProbeRole.IDLE: 0.2}
#: Drawn tip sphere diameter and caption height [µm], before ``scale``.
TIP_DIAMETER_UM = 12.0
CAPTION_HEIGHT_UM = 40.0
CAPTION_OFFSET_UM = 350.0


def tips_um(msg: PoseArray) -> np.ndarray:
    """Tip positions of a ``/tip_poses`` message, shape (4, 3), world [µm].

    Raises
    ------
    ValueError
        If the message does not hold four poses.
    """
    if len(msg.poses) != 4:
        raise ValueError(f"/tip_poses holds 4 poses, this message {len(msg.poses)}")
    return (
        np.array([(p.position.x, p.position.y, p.position.z) for p in msg.poses], dtype=float)
        * UM_PER_M
    )


def object_pose_um(msg: PoseStamped) -> tuple[np.ndarray, np.ndarray]:
    """``(position [µm], quaternion [x, y, z, w])`` of an ``/object_pose`` message."""
    p, q = msg.pose.position, msg.pose.orientation
    return np.array([p.x, p.y, p.z]) * UM_PER_M, np.array([q.x, q.y, q.z, q.w])


def points_msgs(points_um: np.ndarray, scale: float = 1.0) -> list[Point]:
    """``geometry_msgs/Point`` list of ``points_um`` (shape (n, 3), µm) in metres × scale."""
    factor = scale / UM_PER_M
    return [Point(x=x, y=y, z=z) for x, y, z in (np.asarray(points_um) * factor).tolist()]


def _rgba(hex_colour: str, alpha: float) -> ColorRGBA:
    r, g, b = (int(hex_colour[i : i + 2], 16) / 255.0 for i in (1, 3, 5))
    return ColorRGBA(r=r, g=g, b=b, a=float(alpha))


def marker_array_from_view(
    view: SceneView,
    header: Header,
    *,
    scale: float = 1.0,
    object_points: Sequence[Point] | None = None,
) -> MarkerArray:
    """The markers of one scene (see the module docstring for what is drawn).

    Parameters
    ----------
    view : SceneView
    header : std_msgs/Header
        Stamp and frame of every marker (the tip poses' header).
    scale : float
        Magnification: 1 draws true size in metres.
    object_points : sequence of Point, optional
        ``points_msgs(view.object_triangles_object_um, scale)``, if the caller caches it
        (the object's points do not change within a plan; building them is most of the
        cost of a message).
    """
    factor = scale / UM_PER_M

    def marker(ns: str, mid: int, kind: int) -> Marker:
        m = Marker(header=header, ns=ns, id=mid, type=kind, action=Marker.ADD)
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = 1.0
        return m

    markers: list[Marker] = []
    obj = marker("object", 0, Marker.TRIANGLE_LIST)
    if view.object_position_um is not None and len(view.object_triangles_object_um):
        x, y, z = (view.object_position_um * factor).tolist()
        qx, qy, qz, qw = np.asarray(view.object_quat, dtype=float).tolist()
        obj.pose = Pose()
        obj.pose.position.x, obj.pose.position.y, obj.pose.position.z = x, y, z
        o = obj.pose.orientation
        o.x, o.y, o.z, o.w = qx, qy, qz, qw
        obj.points = (
            list(object_points)
            if object_points is not None
            else points_msgs(view.object_triangles_object_um, scale)
        )
        obj.color = ColorRGBA(
            r=OBJECT_RGBA[0], g=OBJECT_RGBA[1], b=OBJECT_RGBA[2], a=OBJECT_RGBA[3]
        )
    else:
        obj.action = Marker.DELETE
    markers.append(obj)

    for k in range(view.probe_triangles_world_um.shape[0]):
        if view.probe_triangles_world_um.shape[1] == 0:
            break
        cone = marker("probes", k + 1, Marker.TRIANGLE_LIST)
        cone.points = points_msgs(view.probe_triangles_world_um[k], scale)
        cone.color = _rgba(PROBE_COLOURS[k], ROLE_ALPHA[ProbeRole(int(view.roles[k]))])
        markers.append(cone)

    tips = marker("tips", 0, Marker.SPHERE_LIST)
    tips.scale.x = tips.scale.y = tips.scale.z = TIP_DIAMETER_UM * factor
    tips.points = points_msgs(view.tips_world_um, scale)
    tips.colors = [_rgba(c, 1.0) for c in PROBE_COLOURS]
    tips.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
    markers.append(tips)

    caption = marker("caption", 0, Marker.TEXT_VIEW_FACING)
    anchor = (
        view.object_position_um
        if view.object_position_um is not None
        else view.tips_world_um.mean(axis=0)
    )
    x, y, z = ((anchor + np.array([0.0, 0.0, CAPTION_OFFSET_UM])) * factor).tolist()
    caption.pose.position.x, caption.pose.position.y, caption.pose.position.z = x, y, z
    caption.scale.x = caption.scale.y = caption.scale.z = CAPTION_HEIGHT_UM * factor
    caption.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
    caption.text = view.caption
    markers.append(caption)
    return MarkerArray(markers=markers)
