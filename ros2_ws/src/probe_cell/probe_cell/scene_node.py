"""``probe-scene``: the cell as 3D markers, for Foxglove (or RViz) live and in recordings.

Subscribes to the cell's ``execute``, ``tip_poses``, ``object_pose`` and
``execution_status`` and publishes ``scene`` (``visualization_msgs/msg/MarkerArray``): the
object mesh at its pose, the four probe cones at their tips (opaque while holding,
translucent while attaching or detaching, faint when idle), the tips, and a caption with
the step being executed (:mod:`probe_cell.conversions` lists the markers).

Thin: messages → :func:`probe_cell.scene.scene_view` → :func:`marker_array_from_view`.
The driver stamps the samples of one control tick alike; the node draws a tick once its
tip poses, status and object pose (after the first one) are all in
(:class:`~probe_cell.scene.TickAssembler`), so a scene never mixes two ticks, and at most
one tick per ``1/rate`` of stamps: the scene rate follows the driver's clock (and a
replayed recording's) rather than this node's.

Security: like the planner, the node reads object meshes only by name from its
``objects_dir`` (or the bundled objects), with the same size limits; it never opens the
file path a plan message carries. A plan whose object it cannot load is drawn as the
convex hull of the plan's contact points.

Examples::

    probe-scene                                  # 10 Hz, true size
    probe-scene --ros-args -p rate:=30.0 -p scale:=1000.0
"""

from __future__ import annotations

import json
import sys
from collections import OrderedDict

import numpy as np
import rclpy
from geometry_msgs.msg import PoseArray, PoseStamped
from probe_msgs.msg import ExecutionStatus, ManipulationPlan
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from visualization_msgs.msg import MarkerArray

from probe_cell.conversions import marker_array_from_view, object_pose_um, points_msgs, tips_um
from probe_cell.scene import (
    ObjectGeometry,
    SceneModel,
    TickAssembler,
    contact_hull_geometry,
    mesh_geometry,
    scene_view,
)
from probe_driver_sim.conversions import MAX_PLAN_BYTES
from probe_planner.core.errors import PlannerError
from probe_planner.core.mesh import DEFAULT_MAX_BYTES, DEFAULT_MAX_FACES
from probe_planner.core.objects import resolve_object
from probe_planner.dds import apply_dds_defaults

__all__ = ["SceneNode", "main"]

QOS_DEPTH = 10
#: Plans and objects kept (a plan is shown once the driver reports on it).
KEEP_PLANS = 8

_STATE_NAMES = {
    ExecutionStatus.STATE_IDLE: "idle",
    ExecutionStatus.STATE_EXECUTING: "executing",
    ExecutionStatus.STATE_SUCCEEDED: "succeeded",
    ExecutionStatus.STATE_CANCELLED: "cancelled",
    ExecutionStatus.STATE_REJECTED: "rejected",
    ExecutionStatus.STATE_FAILED: "failed",
}

_PARAMETERS = {
    "rate": (10.0, "most scenes per second, by the tip poses' stamps [Hz]"),
    "scale": (1.0, "magnification of the drawn scene (1 = true size in metres)"),
    "cone_length": (0.0, "drawn cone height [µm] (0 = the probes' modelled length)"),
    "cone_segments": (16, "facets around each cone"),
    "objects_dir": ("", "directory of user mesh files ('' = bundled objects only)"),
    "max_mesh_bytes": (DEFAULT_MAX_BYTES, "largest accepted mesh file [bytes]"),
    "max_mesh_faces": (DEFAULT_MAX_FACES, "largest accepted number of mesh triangles"),
}


class SceneNode(Node):
    """Publishes the cell's 3D scene as markers.

    Parameters
    ----------
    node_name : str
    **kwargs
        Passed to ``rclpy.node.Node`` (``context``, ``parameter_overrides``...).

    Raises
    ------
    ValueError
        Invalid parameters (non-positive rate or scale, fewer than 3 cone segments).
    """

    def __init__(self, node_name: str = "probe_scene", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        values = {
            name: self.declare_parameter(name, default, ParameterDescriptor(description=text)).value
            for name, (default, text) in _PARAMETERS.items()
        }
        self.rate = float(values["rate"])
        self.scale = float(values["scale"])
        self.cone_length = float(values["cone_length"])
        self.segments = int(values["cone_segments"])
        if not (np.isfinite(self.rate) and self.rate > 0):
            raise ValueError(f"rate must be positive, got {self.rate!r}")
        if not (np.isfinite(self.scale) and self.scale > 0):
            raise ValueError(f"scale must be positive, got {self.scale!r}")
        if not (np.isfinite(self.cone_length) and self.cone_length >= 0):
            raise ValueError(f"cone_length must be >= 0, got {self.cone_length!r}")
        if self.segments < 3:
            raise ValueError(f"cone_segments must be >= 3, got {self.segments!r}")
        self._objects_dir = values["objects_dir"] or None
        self._limits = {
            "max_bytes": int(values["max_mesh_bytes"]),
            "max_faces": int(values["max_mesh_faces"]),
        }

        self._plans: OrderedDict[str, tuple[SceneModel, list]] = OrderedDict()
        self._geometries: OrderedDict[str, ObjectGeometry] = OrderedDict()
        self._ticks = TickAssembler(round(1e9 / self.rate))
        self.published = 0

        self._pub = self.create_publisher(MarkerArray, "scene", QOS_DEPTH)
        # Raw: the plan's size is checked before it is deserialised (as in the driver).
        self.create_subscription(ManipulationPlan, "execute", self._on_plan, QOS_DEPTH, raw=True)
        self.create_subscription(PoseArray, "tip_poses", self._on_tips, QOS_DEPTH)
        self.create_subscription(PoseStamped, "object_pose", self._on_object, QOS_DEPTH)
        self.create_subscription(ExecutionStatus, "execution_status", self._on_status, QOS_DEPTH)
        self.get_logger().info(
            f"ready: scene at up to {self.rate:g} Hz, scale {self.scale:g}, objects from "
            f"{self._objects_dir or 'the bundled set'}"
        )

    # -- inputs --------------------------------------------------------------------------

    def _geometry(self, msg: ManipulationPlan, plan: dict) -> ObjectGeometry:
        """The object's mesh by name from the configured directory; else the contact hull."""
        name = msg.object_name
        if name in self._geometries:
            self._geometries.move_to_end(name)
            return self._geometries[name]
        try:
            obj = resolve_object(name, self._objects_dir, **self._limits)
            geometry = mesh_geometry(obj.mesh.vertices, obj.mesh.faces, name)
        except PlannerError as exc:
            self.get_logger().warning(f"drawing {name!r} as its contacts' hull: {exc}")
            points = [c["point"] for c in plan.get("contacts") or []]
            geometry = contact_hull_geometry(np.asarray(points, dtype=float))
        self._geometries[name] = geometry
        while len(self._geometries) > KEEP_PLANS:
            self._geometries.popitem(last=False)
        return geometry

    def _on_plan(self, data: bytes) -> None:
        if len(data) > MAX_PLAN_BYTES:
            self.get_logger().warning(
                f"ignoring a plan of {len(data)} bytes (more than {MAX_PLAN_BYTES})"
            )
            return
        msg = deserialize_message(data, ManipulationPlan)
        try:
            plan = json.loads(msg.plan_json)
            model = SceneModel.from_plan_document(
                plan,
                self._geometry(msg, plan),
                plan_id=msg.plan_id,
                cone_length_um=self.cone_length or None,
            )
        except (ValueError, KeyError, TypeError) as exc:
            # The driver judges plans; the scene only declines to draw what it cannot read.
            self.get_logger().warning(f"not drawing plan {msg.plan_id!r}: {exc}")
            return
        points = points_msgs(model.geometry.triangle_points_object_um, self.scale)
        self._plans[msg.plan_id] = (model, points)
        while len(self._plans) > KEEP_PLANS:
            self._plans.popitem(last=False)

    def _on_object(self, msg: PoseStamped) -> None:
        self._add(msg.header, "object", object_pose_um(msg))

    def _on_status(self, msg: ExecutionStatus) -> None:
        self._add(msg.header, "status", msg)

    def _on_tips(self, msg: PoseArray) -> None:
        try:
            tips = tips_um(msg)
        except ValueError as exc:
            self.get_logger().warning(f"ignoring tip poses: {exc}", throttle_duration_sec=10.0)
            return
        self._add(msg.header, "tips", (msg.header, tips))

    def _add(self, header, kind: str, value) -> None:
        stamp_ns = header.stamp.sec * 1_000_000_000 + header.stamp.nanosec
        tick = self._ticks.add(stamp_ns, kind, value)
        if tick is not None:
            tips_header, tips = tick.tips_world_um
            self._pub.publish(self.scene(tips_header, tips, tick.status, tick.object_pose))
            self.published += 1

    # -- output --------------------------------------------------------------------------

    def scene(
        self,
        header,
        tips_world_um: np.ndarray,
        status: ExecutionStatus,
        object_pose: tuple[np.ndarray, np.ndarray] | None,
    ) -> MarkerArray:
        """The markers of one tick: tips (world [µm]), status, object pose (or None)."""
        entry = self._plans.get(status.plan_id)
        model, points = entry if entry is not None else (None, None)
        position, quat = object_pose if object_pose is not None else (None, None)
        view = scene_view(
            model,
            tips_world_um,
            object_position_um=position,
            object_quat=quat,
            step_index=status.step_index,
            step_progress=status.step_progress,
            state=_STATE_NAMES.get(status.state, ""),
            finished=status.state == ExecutionStatus.STATE_SUCCEEDED,
            segments=self.segments,
        )
        return marker_array_from_view(view, header, scale=self.scale, object_points=points)


def main(args: list[str] | None = None) -> int:
    """``probe-scene [--ros-args ...]``: serve the scene until Ctrl-C."""
    apply_dds_defaults()  # discovery stays on this host unless configured
    rclpy.init(args=args)
    node = None
    try:
        node = SceneNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as exc:
        print(f"probe-scene: {exc}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
