"""The ``probe-driver-sim`` node: ``/execute`` and ``/cancel`` in, the cell's state out.

Thin: parameters → :class:`~probe_driver_sim.driver.SimulatedDriver`; messages are turned
into core records (and back) by :mod:`probe_driver_sim.conversions`. One control timer on
the node clock drives everything; no callback blocks.

Topics (relative names, so ``/execute`` etc. in the root namespace):

- subscribes ``execute`` (probe_msgs/msg/ManipulationPlan), ``cancel`` (std_msgs/msg/Empty);
- publishes at ``control_rate``: ``tip_poses`` (geometry_msgs/msg/PoseArray),
  ``joint_states`` (sensor_msgs/msg/JointState), ``object_pose``
  (geometry_msgs/msg/PoseStamped, once an object has been placed) and
  ``execution_status`` (probe_msgs/msg/ExecutionStatus); the samples of one tick share one
  header stamp. A status is also published at once on a plan's acceptance, rejection or
  cancel.

A plan beyond the size limits of :mod:`probe_driver_sim.conversions` (``MAX_PLAN_BYTES``
serialised, ``MAX_PLAN_STEPS``...) is rejected with a size reason; the byte limit is checked
on the raw message, before it is deserialised.

With the ``state_file`` parameter set, every tick whose tips or status changed is written
to that file (atomically: a temporary file, then ``os.replace``), and a restarted node
starts idle with the probes at the tips it finds there instead of at home, holding no
object and no plan, its status message saying so (see docs/robustness.md, "Faults").
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from geometry_msgs.msg import PoseArray, PoseStamped
from probe_msgs.msg import ExecutionStatus, ManipulationPlan
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty

from probe_driver_sim.config import DriverSettings, load_driver_settings, load_stages
from probe_driver_sim.conversions import (
    MAX_PLAN_BYTES,
    clip_plan_id,
    driver_plan_from_msg,
    joint_state_from_sample,
    plan_id_from_serialized,
    pose_array_from_tips,
    pose_stamped_from_object,
    status_msg_from_status,
)
from probe_driver_sim.driver import (
    STARTED_MESSAGE,
    DriverSnapshot,
    ExecutionState,
    SimulatedDriver,
    restart_message,
)
from probe_driver_sim.errors import DriverConfigError, PlanRejectedError
from probe_driver_sim.motion import home_tips_world, probe_quaternion_from_axis
from probe_planner.entrypoints import spin_node

QOS_DEPTH = 10

_DESCRIPTIONS = {
    "driver_config": "driver YAML read for the defaults of the other parameters ('' = shipped)",
    "control_rate": "control loop and publishing rate [Hz]",
    "time_scale": "simulation speed factor (trajectory seconds per node-clock second)",
    "probes_config": "probe layout YAML ('' = probe_planner/config/probes.yaml)",
    "frame_id": "frame of every published header",
    "home_center": "where objects are expected, world [µm]",
    "home_distance": "home tip = home_center + home_distance * axis [µm]",
    "state_file": "file keeping the last tips across restarts ('' = none: restart at home)",
}


class DriverSimNode(Node):
    """Simulated four-probe driver.

    Parameters
    ----------
    node_name : str
    **kwargs
        Passed to ``rclpy.node.Node`` (``context``, ``namespace``, ``parameter_overrides``...).

    Raises
    ------
    DriverConfigError
        Invalid parameters, driver YAML or probe layout.
    """

    def __init__(self, node_name: str = "probe_driver_sim", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self.settings = self._read_settings()
        stages = load_stages(self.settings.probes_config)
        home = home_tips_world(stages, self.settings.home_center, self.settings.home_distance)
        state_file = self.declare_parameter(
            "state_file", "", ParameterDescriptor(description=_DESCRIPTIONS["state_file"])
        ).value
        self._state_path = Path(state_file).expanduser() if state_file else None
        self._saved: DriverSnapshot | None = None
        self._save_failed = False
        tips, message = self._restore(stages, home)
        self.driver = SimulatedDriver(
            stages,
            tips,
            self.settings.control_period,
            self.settings.time_scale,
            status_message=message,
        )
        self._probe_orientations = [probe_quaternion_from_axis(s.axis_world) for s in stages]
        self._frame = self.settings.frame_id

        self._tip_pub = self.create_publisher(PoseArray, "tip_poses", QOS_DEPTH)
        self._joint_pub = self.create_publisher(JointState, "joint_states", QOS_DEPTH)
        self._object_pub = self.create_publisher(PoseStamped, "object_pose", QOS_DEPTH)
        self._status_pub = self.create_publisher(ExecutionStatus, "execution_status", QOS_DEPTH)
        # Raw: a plan's size is checked before rclpy spends seconds deserialising a huge one.
        self.create_subscription(ManipulationPlan, "execute", self._on_execute, QOS_DEPTH, raw=True)
        self.create_subscription(Empty, "cancel", self._on_cancel, QOS_DEPTH)
        self._origin_ns = self.get_clock().now().nanoseconds
        self._timer = self.create_timer(self.settings.control_period, self._on_tick)
        self.get_logger().info(
            f"ready: {len(stages)} stages ({self.settings.probes_config or 'default layout'}), "
            f"{self.settings.control_rate:g} Hz, time scale {self.settings.time_scale:g}, "
            f"frame {self._frame!r}; {message}"
        )

    def _read_settings(self) -> DriverSettings:
        self.declare_parameter(
            "driver_config", "", ParameterDescriptor(description=_DESCRIPTIONS["driver_config"])
        )
        path = self.get_parameter("driver_config").value
        defaults = load_driver_settings(path or None).to_dict()
        values = {}
        for name, default in defaults.items():
            if isinstance(default, tuple):
                default = [float(x) for x in default]
            descriptor = ParameterDescriptor(description=_DESCRIPTIONS[name])
            values[name] = self.declare_parameter(name, default, descriptor).value
        try:
            return DriverSettings.from_dict(values)
        except TypeError as exc:
            raise DriverConfigError(f"bad driver parameter: {exc}") from exc

    def _restore(self, stages, home):
        """Tips and initial status message: from the state file if usable, else home."""
        path = self._state_path
        if path is None or not path.exists():
            return home, STARTED_MESSAGE
        try:
            snapshot = DriverSnapshot.from_json(path.read_text(encoding="utf-8"), stages)
        except (OSError, DriverConfigError) as exc:
            # A damaged file must not stop the driver; home is a known, safe place.
            self.get_logger().warning(f"ignoring state file {str(path)!r}: {exc}")
            return home, f"{STARTED_MESSAGE} (state file {str(path)!r} unusable: {exc})"
        self._saved = snapshot
        return snapshot.tips_world, restart_message(snapshot, f"state file {str(path)!r}")

    def _save(self, tick) -> None:
        """Persist the tick's tips and status when they changed (atomic replace)."""
        snapshot = DriverSnapshot.from_tick(tick)
        if self._state_path is None or snapshot.same_as(self._saved):
            return
        tmp = self._state_path.with_name(self._state_path.name + ".tmp")
        try:
            tmp.write_text(snapshot.to_json(), encoding="utf-8")
            os.replace(tmp, self._state_path)
        except OSError as exc:
            if not self._save_failed:  # once, not at every tick
                self.get_logger().error(f"cannot write state file {str(tmp)!r}: {exc}")
            self._save_failed = True
            return
        self._saved = snapshot

    def _now(self):
        now = self.get_clock().now()
        return now, (now.nanoseconds - self._origin_ns) * 1e-9

    def _publish_status(self, status, stamp) -> None:
        self._status_pub.publish(status_msg_from_status(status, stamp, self._frame))

    def _on_execute(self, data: bytes) -> None:
        now, seconds = self._now()
        if len(data) > MAX_PLAN_BYTES:
            status = self.driver.refuse(
                plan_id_from_serialized(data),
                0,
                f"plan message is {len(data)} bytes, more than {MAX_PLAN_BYTES}",
            )
            self.get_logger().warning(status.message)
            self._publish_status(status, now.to_msg())
            return
        msg = deserialize_message(data, ManipulationPlan)
        try:
            plan = driver_plan_from_msg(msg)
        except PlanRejectedError as exc:
            status = self.driver.refuse(clip_plan_id(msg.plan_id), len(msg.steps), str(exc))
        else:
            status = self.driver.execute(plan, seconds)
        if status.state == ExecutionState.REJECTED:
            self.get_logger().warning(status.message)
        else:
            self.get_logger().info(f"executing plan {msg.plan_id!r} ({len(msg.steps)} steps)")
        self._publish_status(status, now.to_msg())

    def _on_cancel(self, _msg: Empty) -> None:
        now, seconds = self._now()
        status = self.driver.cancel(seconds)
        if status is None:
            self.get_logger().info("cancel: no plan is executing")
            return
        self.get_logger().info(f"plan {status.plan_id!r} {status.message}")
        self._publish_status(status, now.to_msg())

    def _on_tick(self) -> None:
        now, seconds = self._now()
        try:
            tick = self.driver.tick(seconds)
        except Exception as exc:  # a bug must not kill the node: stop and report FAILED
            status = self.driver.fail(f"internal error: {type(exc).__name__}: {exc}")
            self.get_logger().error(status.message)
            tick = self.driver.tick(seconds)
        stamp = now.to_msg()
        sample = tick.sample
        self._tip_pub.publish(
            pose_array_from_tips(sample.tips_world, self._probe_orientations, stamp, self._frame)
        )
        self._joint_pub.publish(joint_state_from_sample(sample, stamp, self._frame))
        if tick.has_object:
            self._object_pub.publish(
                pose_stamped_from_object(
                    sample.object_position, sample.object_orientation, stamp, self._frame
                )
            )
        self._publish_status(tick.status, stamp)
        self._save(tick)
        for event in tick.events:
            self.get_logger().info(event)


def main(args=None) -> int:
    """Console script ``probe-driver-sim`` (ROS arguments: ``--ros-args -p time_scale:=20``)."""
    return spin_node("probe-driver-sim", DriverSimNode, args, config_errors=DriverConfigError)


if __name__ == "__main__":
    sys.exit(main())
