"""The ``probe-trajectory-bridge`` node: plans on stages under a joint trajectory controller.

A lab's real XYZ stages under ros2_control (hardware interface + joint_state_broadcaster +
joint_trajectory_controller) take the cell's plans through this node, with the contract
of the simulator (docs/driver.md, "Real stages"):

- subscribes ``execute`` (probe_msgs/msg/ManipulationPlan) and ``cancel``
  (std_msgs/msg/Empty), publishes ``execution_status`` (probe_msgs/msg/ExecutionStatus, at
  ``status_rate`` and at once on acceptance, rejection and cancel);
- sends each accepted plan's motion to ``<controller>/joint_trajectory``
  (trajectory_msgs/msg/JointTrajectory, the controller's topic interface: control_msgs and
  its action are not among the PyPI wheels), an empty trajectory to stop;
- reads the stages on ``joint_states`` (sensor_msgs/msg/JointState, by joint name).

Thin: messages → :class:`~probe_driver.bridge.TrajectoryBridge` and back through
:mod:`probe_driver.conversions`. The stage limits, speeds and the probe layout are the
cell's probe layout file (``probes_config``), as for the simulator.
"""

from __future__ import annotations

import sys

from builtin_interfaces.msg import Time
from probe_msgs.msg import ExecutionStatus, ManipulationPlan
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty
from trajectory_msgs.msg import JointTrajectory

from probe_common.errors import ConfigError
from probe_common.probes import default_probe_set, load_probe_set
from probe_common.ros.node_runner import spin_node
from probe_common.stamps import ns_from_stamp, sec_nanosec_from_ns
from probe_driver.bridge import BridgeCommand, BridgeTolerances, TrajectoryBridge
from probe_driver.conversions import (
    driver_plan_from_msg,
    joint_trajectory_msg_from_points,
    status_msg_from_status,
    tips_from_joint_state,
)
from probe_driver.errors import DriverConfigError, PlanRejectedError
from probe_driver.stages import check_stages
from probe_driver.status import PlanDeliveries

QOS_DEPTH = 10

#: Parameters: (default, description). Read once at start (read-only).
PARAMETERS = {
    "controller": ("joint_trajectory_controller", "the controller: <controller>/joint_trajectory"),
    "joint_states_topic": ("joint_states", "where the stages' joint states come from"),
    "probes_config": ("", "probe layout YAML ('' = probe_common/config/probes.yaml)"),
    "frame_id": ("world", "frame of the published headers"),
    "point_period": (0.01, "largest time between two trajectory points [s]"),
    "status_rate": (50.0, "execution_status rate [Hz]"),
    "lead_time": (0.5, "a command starts this long after it is sent [s]"),
    "path_tolerance_um": (50.0, "a tip farther than this from its path fails the plan [µm]"),
    "goal_tolerance_um": (1.0, "every tip within this of the goal ends the plan [µm]"),
    "goal_time_s": (5.0, "the goal must be reached within this after the nominal end [s]"),
}


def _load_stages(probes_config: str):
    """The stages of a probe layout file ('' = the cell's default)."""
    try:
        probe_set = load_probe_set(probes_config) if probes_config else default_probe_set()
    except ConfigError as exc:
        raise DriverConfigError(str(exc)) from exc
    return check_stages(probe_set)


class TrajectoryBridgeNode(Node):
    """``/execute`` on controller-driven stages (module docstring).

    Raises
    ------
    DriverConfigError
        Bad parameters or probe layout.
    """

    def __init__(self, node_name: str = "probe_trajectory_bridge", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        p = {
            name: self.declare_parameter(
                name, default, ParameterDescriptor(description=text, read_only=True)
            ).value
            for name, (default, text) in PARAMETERS.items()
        }
        try:
            tolerances = BridgeTolerances(
                float(p["path_tolerance_um"]),
                float(p["goal_tolerance_um"]),
                float(p["goal_time_s"]),
            )
            if not (float(p["point_period"]) > 0 and float(p["status_rate"]) > 0):
                raise ValueError("point_period and status_rate must be > 0")
        except ValueError as exc:
            raise DriverConfigError(f"bad bridge parameter: {exc}") from exc
        self.bridge = TrajectoryBridge(
            _load_stages(p["probes_config"]),
            float(p["point_period"]),
            tolerances,
            lead_time=float(p["lead_time"]),
        )
        self._frame = p["frame_id"]
        self._deliveries = PlanDeliveries()  # /execute is idempotent by plan id
        self._command_pub = self.create_publisher(
            JointTrajectory, f"{p['controller']}/joint_trajectory", QOS_DEPTH
        )
        self._status_pub = self.create_publisher(ExecutionStatus, "execution_status", QOS_DEPTH)
        self.create_subscription(ManipulationPlan, "execute", self._on_execute, QOS_DEPTH)
        self.create_subscription(Empty, "cancel", self._on_cancel, QOS_DEPTH)
        self.create_subscription(
            JointState, p["joint_states_topic"], self._on_joint_state, QOS_DEPTH
        )
        self.create_timer(1.0 / float(p["status_rate"]), self._on_timer)
        feedback = self.resolve_topic_name(p["joint_states_topic"])
        self.get_logger().info(
            f"ready: plans on {self.resolve_topic_name('execute')} -> "
            f"{self._command_pub.topic_name}, feedback {feedback}"
        )

    def _now(self) -> tuple[Time, float]:
        ns = self.get_clock().now().nanoseconds
        sec, nanosec = sec_nanosec_from_ns(ns)
        return Time(sec=sec, nanosec=nanosec), ns * 1e-9

    def _publish(self, status, stamp: Time) -> None:
        self._status_pub.publish(status_msg_from_status(status, stamp, self._frame))

    def _send(self, command: BridgeCommand | None) -> None:
        """The command to the controller: points to start at a time, or a stop."""
        if command is None or command.points is None:
            self._command_pub.publish(JointTrajectory())  # empty: hold where they are
            return
        msg = joint_trajectory_msg_from_points(command.points, Time(), self._frame)
        # Stamped once built (thousands of points take a while): due lead_time from now.
        start = self._now()[1] + self.bridge.lead_time
        sec, nanosec = sec_nanosec_from_ns(round(start * 1e9))
        msg.header.stamp = Time(sec=sec, nanosec=nanosec)
        self.bridge.reschedule(start)
        self._command_pub.publish(msg)

    def _on_execute(self, msg: ManipulationPlan) -> None:
        if not self._deliveries.take(msg.plan_id):
            # The executive sends a plan again until a status names it (PlanDeliveries).
            self.get_logger().debug(f"plan {msg.plan_id!r} received again: dropped (a repeat)")
            return
        stamp, now = self._now()
        try:
            plan = driver_plan_from_msg(msg)
        except PlanRejectedError as exc:
            status = self.bridge.refuse(msg.plan_id, str(exc))
        else:
            status, command = self.bridge.execute(plan, now)
            if command is not None:
                self._send(command)
                self.get_logger().info(
                    f"executing plan {plan.plan_id!r}: {len(command.points.times)} points, "
                    f"{command.points.duration:.3f} s"
                )
        if status.state == ExecutionStatus.STATE_REJECTED:
            self._deliveries.release(msg.plan_id)  # a repeat is refused again
            self.get_logger().warning(status.message)
        self._publish(status, stamp)

    def _on_cancel(self, _msg: Empty) -> None:
        stamp, now = self._now()
        status = self.bridge.cancel(now)
        if status is None:
            return
        self._send(None)
        self.get_logger().info(f"plan {status.plan_id!r} {status.message}")
        self._publish(status, stamp)

    def _on_joint_state(self, msg: JointState) -> None:
        try:
            tips = tips_from_joint_state(msg)
        except ValueError as exc:
            self.get_logger().warning(f"joint_states ignored: {exc}", throttle_duration_sec=5)
            return
        ns = ns_from_stamp(msg.header.stamp) or self.get_clock().now().nanoseconds
        ended = self.bridge.on_feedback(tips, ns * 1e-9)
        if ended is not None:
            self._send(None)
            self.get_logger().error(ended.message)
            self._publish(ended, self._now()[0])

    def _on_timer(self) -> None:
        if not self.bridge.has_feedback:
            return
        stamp, now = self._now()
        was_running = self.bridge.executing
        status = self.bridge.tick(now)
        if was_running and not self.bridge.executing:
            self.get_logger().info(status.message)
        self._publish(status, stamp)


def main(args=None) -> int:
    """Console script ``probe-trajectory-bridge``
    (``--ros-args -p controller:=/stages/joint_trajectory_controller``)."""
    return spin_node(
        "probe-trajectory-bridge", TrajectoryBridgeNode, args, config_errors=DriverConfigError
    )


if __name__ == "__main__":
    sys.exit(main())
