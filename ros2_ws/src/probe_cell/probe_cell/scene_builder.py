"""The cell's 3D scene from its messages, without a node: :class:`SceneBuilder`.

Shared by the live ``probe-scene`` node (:mod:`probe_cell.scene_node`) and the offline
rewriter that adds ``/scene`` to a recording (:mod:`probe_cell.scene_rewrite`), so both
draw the same scenes. Messages → :class:`~probe_cell.scene.TickAssembler` (a tick is drawn
once its tip poses, status and object pose are all in, at most one per cell of a fixed
``1/rate`` grid of stamps) → :func:`probe_cell.scene.scene_view` →
:func:`probe_cell.conversions.marker_array_from_view`. Lengths in the messages are metres;
the scene model is µm (world frame), converted in :mod:`probe_cell.conversions`.

Security: object meshes are read only by name from ``objects_dir`` (or the bundled
objects), with the planner's size limits; never from the file path a plan message
carries. A plan whose object cannot be loaded is drawn as the convex hull of the plan's
contact points.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import PoseArray, PoseStamped
from probe_msgs.msg import ExecutionStatus, ManipulationPlan
from rclpy.serialization import deserialize_message
from visualization_msgs.msg import MarkerArray

from probe_cell.conversions import (
    marker_array_from_view,
    object_pose_um,
    points_msgs,
    tips_um,
)
from probe_cell.scene import (
    ObjectGeometry,
    SceneModel,
    TickAssembler,
    contact_hull_geometry,
    mesh_geometry,
    scene_view,
)
from probe_common.execution import execution_state_name
from probe_common.stamps import ns_from_stamp
from probe_driver.conversions import MAX_PLAN_BYTES
from probe_planner.conversions import plan_from_plan_msg
from probe_planner.core.errors import PlannerError
from probe_planner.core.mesh import DEFAULT_MAX_BYTES, DEFAULT_MAX_FACES
from probe_planner.core.objects import resolve_object
from probe_planner.core.plan import Plan

__all__ = ["KEEP_PLANS", "SceneBuilder", "SceneSettings"]

#: Plans and objects kept (a plan is shown once the driver reports on it).
KEEP_PLANS = 8


def _tick_has_object(status: ExecutionStatus) -> bool | None:
    """Whether the driver's tick of ``status`` carries an object pose, when the status
    tells: while executing it always does; idle means no plan ran since the driver started
    (or restarted), so it holds none. After a plan ended it holds the object it had."""
    if status.state == ExecutionStatus.STATE_EXECUTING:
        return True
    if status.state == ExecutionStatus.STATE_IDLE:
        return False
    return None


@dataclass(frozen=True)
class SceneSettings:
    """How scenes are drawn (the node's parameters and the offline pass's options).

    Raises
    ------
    ValueError
        Non-positive or non-finite rate or scale, negative cone length, fewer than 3 cone
        segments.
    """

    rate: float = 10.0
    scale: float = 1.0
    cone_length_um: float = 0.0
    cone_segments: int = 16
    objects_dir: str | None = None
    max_mesh_bytes: int = DEFAULT_MAX_BYTES
    max_mesh_faces: int = DEFAULT_MAX_FACES

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate) and self.rate > 0):
            raise ValueError(f"rate must be positive, got {self.rate!r}")
        if not (math.isfinite(self.scale) and self.scale > 0):
            raise ValueError(f"scale must be positive, got {self.scale!r}")
        if not (math.isfinite(self.cone_length_um) and self.cone_length_um >= 0):
            raise ValueError(f"cone_length_um must be >= 0, got {self.cone_length_um!r}")
        if self.cone_segments < 3:
            raise ValueError(f"cone_segments must be >= 3, got {self.cone_segments!r}")


class SceneBuilder:
    """The scene from the cell's messages, without a node (the node and the offline pass).

    Feed it what arrives on ``execute`` (:meth:`add_plan`, serialised), ``tip_poses``,
    ``object_pose`` and ``execution_status`` (:meth:`add`); :meth:`add` returns the
    ``MarkerArray`` of a tick when the message completed one that is due.

    Parameters
    ----------
    settings : SceneSettings
    warn : callable, optional
        Receives one line per problem (a plan it cannot draw, a mesh it cannot load).
    """

    def __init__(self, settings: SceneSettings, warn: Callable[[str], None] | None = None):
        self.settings = settings
        self._warn = warn or (lambda _line: None)
        self._plans: OrderedDict[str, tuple[SceneModel, list]] = OrderedDict()
        self._geometries: OrderedDict[str, ObjectGeometry] = OrderedDict()
        self._ticks = TickAssembler(round(1e9 / settings.rate), object_rule=_tick_has_object)

    def _geometry(self, name: str, plan: Plan) -> ObjectGeometry:
        """The object's mesh by name from the configured directory; else the contact hull."""
        if name in self._geometries:
            self._geometries.move_to_end(name)
            return self._geometries[name]
        s = self.settings
        try:
            obj = resolve_object(
                name, s.objects_dir, max_bytes=s.max_mesh_bytes, max_faces=s.max_mesh_faces
            )
            geometry = mesh_geometry(obj.mesh.vertices, obj.mesh.faces, name)
        except PlannerError as exc:
            self._warn(f"drawing {name!r} as its contacts' hull: {exc}")
            geometry = contact_hull_geometry(plan.contact_points)
        self._geometries[name] = geometry
        while len(self._geometries) > KEEP_PLANS:
            self._geometries.popitem(last=False)
        return geometry

    def add_plan(self, data: bytes) -> bool:
        """A serialised ``ManipulationPlan``; False if it is not drawn (and why is warned)."""
        if len(data) > MAX_PLAN_BYTES:
            self._warn(f"ignoring a plan of {len(data)} bytes (more than {MAX_PLAN_BYTES})")
            return False
        return self.add_plan_message(deserialize_message(data, ManipulationPlan))

    def add_plan_message(self, msg) -> bool:
        """A decoded ``ManipulationPlan`` (rclpy's, or a recording's own schema through the
        mcap decoder); False if it is not drawn (and why is warned).

        The plan is read from its ``plan_json`` when it has one (recordings made before the
        JSON copy became optional), else rebuilt from the message fields
        (:func:`probe_planner.conversions.plan_from_plan_msg`, the typed reader).
        """
        try:
            plan = plan_from_plan_msg(msg)
        except (PlannerError, AttributeError, ValueError) as exc:
            self._warn(f"not drawing plan {msg.plan_id!r}: {exc}")
            return False
        return self.add_plan_record(msg.plan_id, msg.object_name, plan)

    def add_plan_record(self, plan_id: str, object_name: str, plan: Plan) -> bool:
        """A plan record (``object_name``: the message's, whose mesh is looked up by name);
        False if it is not drawn (and why is warned)."""
        try:
            model = SceneModel.from_plan(
                plan,
                self._geometry(object_name, plan),
                plan_id=plan_id,
                cone_length_um=self.settings.cone_length_um or None,
            )
        except (ValueError, KeyError, TypeError) as exc:
            # The driver judges plans; the scene only declines to draw what it cannot read.
            self._warn(f"not drawing plan {plan_id!r}: {exc}")
            return False
        points = points_msgs(model.geometry.triangle_points_object_um, self.settings.scale)
        self._plans[plan_id] = (model, points)
        while len(self._plans) > KEEP_PLANS:
            self._plans.popitem(last=False)
        return True

    def add(self, msg: PoseArray | PoseStamped | ExecutionStatus) -> MarkerArray | None:
        """A tip-pose, object-pose or status message; the scene it completes, if due."""
        if isinstance(msg, PoseArray):
            try:
                value = (msg.header, tips_um(msg))
            except ValueError as exc:
                self._warn(f"ignoring tip poses: {exc}")
                return None
            kind = "tips"
        elif isinstance(msg, PoseStamped):
            kind, value = "object", object_pose_um(msg)
        elif isinstance(msg, ExecutionStatus):
            kind, value = "status", msg
        else:
            raise TypeError(f"not a cell message: {type(msg).__name__}")
        tick = self._ticks.add(ns_from_stamp(msg.header.stamp), kind, value)
        if tick is None:
            return None
        tips_header, tips = tick.tips_world_um
        return self.scene(tips_header, tips, tick.status, tick.object_pose)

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
            state=execution_state_name(status.state),
            finished=status.state == ExecutionStatus.STATE_SUCCEEDED,
            segments=self.settings.cone_segments,
        )
        return marker_array_from_view(view, header, scale=self.settings.scale, object_points=points)
