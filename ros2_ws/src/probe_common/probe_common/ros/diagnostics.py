"""``/diagnostics`` for every node: the message conversion and a ~1 Hz publisher (ROS).

The convention is diagnostic_updater's (not among the PyPI wheels): a
``diagnostic_msgs/msg/DiagnosticArray`` on the absolute topic ``/diagnostics``, one
``DiagnosticStatus`` per component, named ``"<node name>: <component>"``, with its level,
message, ``hardware_id`` and key/values; rqt_robot_monitor, diagnostic_aggregator and
Foxglove's diagnostics panel read it. The statuses themselves are built by each node from
ROS-free figures (:mod:`probe_common.health`); this module only publishes them.

The timer runs on the steady clock, so the rate is about 1 Hz of wall time whatever the
sim time does; the header stamp is the node's clock (sim time under ``/clock``), so a
recording lines the statuses up with the motion.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from probe_common.health import HealthStatus, Level
from probe_common.ros.interfaces import DIAGNOSTICS_TOPIC, TOPIC_QOS

__all__ = [
    "DIAGNOSTICS_PERIOD",
    "DIAGNOSTICS_QOS",
    "DiagnosticsPublisher",
    "diagnostic_array_from_statuses",
    "status_msg_from_health",
]

#: Publishing period [s, steady clock].
DIAGNOSTICS_PERIOD = 1.0

#: QoS of ``/diagnostics``: the cell's topic profile, reliable, keep-last 10, volatile
#: (diagnostic_updater's default depth is 1; 10 lets a recorder briefly behind keep every
#: array).
DIAGNOSTICS_QOS = TOPIC_QOS


def status_msg_from_health(status: HealthStatus) -> DiagnosticStatus:
    """One ``DiagnosticStatus`` from a :class:`~probe_common.health.HealthStatus`."""
    return DiagnosticStatus(
        level=bytes([int(status.level)]),
        name=status.name,
        message=status.message,
        hardware_id=status.hardware_id,
        values=[KeyValue(key=k, value=v) for k, v in status.values],
    )


def diagnostic_array_from_statuses(statuses: Sequence[HealthStatus], stamp) -> DiagnosticArray:
    """A ``DiagnosticArray`` of ``statuses`` stamped ``stamp`` (builtin_interfaces/Time)."""
    msg = DiagnosticArray(status=[status_msg_from_health(s) for s in statuses])
    msg.header.stamp = stamp
    return msg


class DiagnosticsPublisher:
    """Publishes ``collect()`` on ``/diagnostics`` every ``period`` seconds (steady clock).

    The timer has a callback group of its own, so under a multi-threaded executor the
    statuses go out while another callback of the node is busy. A ``collect`` that raises
    is reported as one ERROR status instead of stopping the node.

    Parameters
    ----------
    node : rclpy.node.Node
    collect : callable
        Returns the node's statuses, a sequence of :class:`~probe_common.health.HealthStatus`.
    period : float
        Publishing period [s].
    """

    def __init__(
        self,
        node: Node,
        collect: Callable[[], Sequence[HealthStatus]],
        period: float = DIAGNOSTICS_PERIOD,
    ) -> None:
        self._node = node
        self._collect = collect
        self.published = 0
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)
        self._timer = node.create_timer(
            period,
            self.publish,
            callback_group=MutuallyExclusiveCallbackGroup(),
            clock=Clock(clock_type=ClockType.STEADY_TIME),
        )

    def publish(self) -> None:
        """Collect and publish now (also what the timer calls)."""
        try:
            statuses = list(self._collect())
        except Exception as exc:  # a bug in a figure must not silence the node's health
            statuses = [
                HealthStatus(
                    f"{self._node.get_name()}: diagnostics",
                    self._node.get_name(),
                    Level.ERROR,
                    f"cannot collect the statuses: {type(exc).__name__}: {exc}",
                )
            ]
        stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(diagnostic_array_from_statuses(statuses, stamp))
        self.published += 1

    def destroy(self) -> None:
        """Remove the timer and the publisher from the node."""
        self._node.destroy_timer(self._timer)
        self._node.destroy_publisher(self._pub)
