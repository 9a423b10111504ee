"""``probe-scene``: the cell as 3D markers, for Foxglove (or RViz) live and in recordings.

Subscribes to the cell's ``execute``, ``tip_poses``, ``object_pose`` and
``execution_status`` and publishes ``scene`` (``visualization_msgs/msg/MarkerArray``): the
object mesh at its pose, the four probe cones at their tips (opaque while holding,
translucent while attaching or detaching, faint when idle), the tips, and a caption with
the step being executed (:mod:`probe_cell.conversions` lists the markers).

Thin: messages → :class:`~probe_cell.scene_builder.SceneBuilder`
(:func:`probe_cell.scene.scene_view` → :func:`~probe_cell.conversions.marker_array_from_view`),
which needs no node, so :func:`probe_cell.scene_rewrite.add_scene` draws the same scenes
offline into a copy of a recording (``probe-scene --recording``: this module's :func:`main`
hands such a command line to :func:`probe_cell.scene_rewrite.main`). The driver stamps
the samples of one control tick alike; the node draws a tick once its tip poses, status
and object pose (after the first one) are all in
(:class:`~probe_cell.scene.TickAssembler`), so a scene never mixes two ticks, and at most
one tick per cell of a fixed ``1/rate`` grid of stamps: the scene rate follows the driver's
clock (and a replayed recording's) rather than this node's, and live and offline scenes
pick the same ticks whatever the order messages arrived in.

Security: like the planner, the node reads object meshes only by name from its
``objects_dir`` (or the bundled objects), with the same size limits; it never opens the
file path a plan message carries. A plan whose object it cannot load is drawn as the
convex hull of the plan's contact points.

Examples::

    probe-scene                                  # 10 Hz, true size
    probe-scene --ros-args -p rate:=30.0 -p scale:=1000.0
    probe-scene --recording run.mcap --output run-scene.mcap   # offline, no ROS graph
"""

from __future__ import annotations

import sys
import time

from geometry_msgs.msg import PoseArray, PoseStamped
from probe_msgs.msg import ExecutionStatus, ManipulationPlan
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from probe_cell import scene_rewrite
from probe_cell.scene_builder import SceneBuilder, SceneSettings
from probe_common.ros.interfaces import (
    EXECUTE_TOPIC,
    EXECUTION_STATUS_TOPIC,
    OBJECT_POSE_TOPIC,
    SCENE_TOPIC,
    TIP_POSES_TOPIC,
    TOPIC_QOS,
)
from probe_common.ros.node_runner import spin_node, split_ros_args
from probe_common.ros.parameters import ParameterSpec, declare_parameters
from probe_common.stamps import ns_from_stamp

__all__ = ["SceneNode", "main"]

#: The node's ROS parameters (one per :class:`SceneSettings` field, defaults from it).
_DESCRIPTIONS = {
    "rate": "most scenes per second, by the tip poses' stamps [Hz]",
    "scale": "magnification of the drawn scene (1 = true size in metres)",
    "cone_length_um": "drawn cone height [µm] (0 = the probes' modelled length)",
    "cone_segments": "facets around each cone",
    "objects_dir": "directory of user mesh files ('' = bundled objects only)",
    "max_mesh_bytes": "largest accepted mesh file [bytes]",
    "max_mesh_faces": "largest accepted number of mesh triangles",
}


class SceneNode(Node):
    """Publishes the cell's 3D scene as markers (a :class:`SceneBuilder` on topics).

    Parameters
    ----------
    node_name : str
    **kwargs
        Passed to ``rclpy.node.Node`` (``context``, ``parameter_overrides``...).

    Raises
    ------
    ValueError
        Invalid parameters (see :class:`SceneSettings`).
    """

    def __init__(self, node_name: str = "probe_scene", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        defaults = SceneSettings()
        # Read at start-up (the builder is made from them): read-only.
        values = declare_parameters(
            self,
            [
                ParameterSpec(
                    name, "" if getattr(defaults, name) is None else getattr(defaults, name), text
                )
                for name, text in _DESCRIPTIONS.items()
            ],
        )
        values["objects_dir"] = values["objects_dir"] or None  # ROS has no None: '' means none
        self.settings = SceneSettings(**values)
        # Throttled: a publisher of malformed tip poses would otherwise log at its rate.
        logger = self.get_logger()
        self.builder = SceneBuilder(
            self.settings, warn=lambda line: logger.warning(line, throttle_duration_sec=1.0)
        )
        self.published = 0
        #: ``(tick stamp, wall clock just before publishing) [ns]`` of the last scene, or
        #: None: with :meth:`McapRecorder.latest_publish_ns`, tells when a recorder has it.
        self.last_scene_ns: tuple[int, int] | None = None

        self._pub = self.create_publisher(MarkerArray, SCENE_TOPIC, TOPIC_QOS)
        # Raw: the plan's size is checked before it is deserialised (as in the driver).
        self.create_subscription(
            ManipulationPlan, EXECUTE_TOPIC, self.builder.add_plan, TOPIC_QOS, raw=True
        )
        for cls, topic in (
            (PoseArray, TIP_POSES_TOPIC),
            (PoseStamped, OBJECT_POSE_TOPIC),
            (ExecutionStatus, EXECUTION_STATUS_TOPIC),
        ):
            self.create_subscription(cls, topic, self._on_message, TOPIC_QOS)
        self.get_logger().info(
            f"ready: scene at up to {self.settings.rate:g} Hz, scale {self.settings.scale:g}, "
            f"objects from {self.settings.objects_dir or 'the bundled set'}"
        )

    def _on_message(self, msg) -> None:
        scene = self.builder.add(msg)
        if scene is not None:
            # One assignment, so a reader in another thread never sees a torn pair.
            self.last_scene_ns = (ns_from_stamp(scene.markers[0].header.stamp), time.time_ns())
            self._pub.publish(scene)
            self.published += 1


def main(args: list[str] | None = None) -> int:
    """``probe-scene [--ros-args ...]``: serve the scene until Ctrl-C.

    ``probe-scene --recording IN.mcap --output OUT.mcap [--rate HZ] [--scale S]
    [--cone-length UM] [--objects-dir DIR]``: add ``/scene`` to a recording instead (no
    ROS graph).
    """
    argv, ros_args = split_ros_args(sys.argv[1:] if args is None else args)
    if argv:
        return scene_rewrite.main(argv)
    return spin_node("probe-scene", SceneNode, ["probe-scene", *ros_args], config_errors=ValueError)


if __name__ == "__main__":
    sys.exit(main())
