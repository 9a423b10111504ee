"""The ``probe-vision-sim`` node: the measured object pose from the driver's ground truth.

Thin: ``object_pose`` (geometry_msgs/msg/PoseStamped, the driver's ground truth) in,
``object_pose_measured`` (geometry_msgs/msg/PoseWithCovarianceStamped) out at the
profile's ``vision_rate_hz`` (30 Hz) on the node clock (sim time with
``use_sim_time:=true``; at most one measurement per new truth). Each measurement is the
newest truth at least ``vision_latency_s`` old, stamped with that truth's stamp (when the
image was taken), with the noise of :class:`~probe_driver_sim.vision.VisionModel`.

Parameters (read-only: read at start-up): ``profile`` (ideal | realistic | harsh | a .yaml
file; the driver's), ``seed`` (of this node's own generator); ``frame_id`` is taken from
the truth.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from rclpy.node import Node

from probe_common.health import TickMeter
from probe_common.ros.diagnostics import DiagnosticsPublisher
from probe_common.ros.geometry_conversions import pose_from_msg
from probe_common.ros.interfaces import OBJECT_POSE_MEASURED_TOPIC, OBJECT_POSE_TOPIC, TOPIC_QOS
from probe_common.ros.node_runner import spin_node
from probe_common.ros.parameters import ParameterSpec, declare_parameters
from probe_common.stamps import ns_from_stamp
from probe_driver.errors import DriverConfigError
from probe_driver_sim.conversions import measured_msg_from_measurement
from probe_driver_sim.disturbances import load_profile
from probe_driver_sim.health import camera_health
from probe_driver_sim.vision import DelayLine, VisionModel


class VisionSimNode(Node):
    """Simulated camera (see the module docstring).

    Raises
    ------
    DriverConfigError
        Unknown profile or bad profile file.
    """

    def __init__(self, node_name: str = "probe_vision_sim", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        # Read at start-up (the model is built from them): read-only.
        values = declare_parameters(
            self,
            [
                ParameterSpec(
                    "profile", "ideal", "disturbance profile: ideal | realistic | harsh | a .yaml"
                ),
                ParameterSpec("seed", 1, "seed of the camera's noise"),
            ],
        )
        name, seed = values["profile"], values["seed"]
        self.profile = load_profile(name)
        self.model = VisionModel(self.profile, np.random.default_rng(int(seed)))
        self._delay = DelayLine(self.profile.vision_latency_s)
        self._headers: dict[int, object] = {}
        self._last_stamp = -1
        self._pub = self.create_publisher(
            PoseWithCovarianceStamped, OBJECT_POSE_MEASURED_TOPIC, TOPIC_QOS
        )
        self.create_subscription(PoseStamped, OBJECT_POSE_TOPIC, self._on_truth, TOPIC_QOS)
        self.create_timer(1.0 / self.profile.vision_rate_hz, self._on_timer)
        # Health: measurements on the node clock (rate), and the wall time of the last one
        # (staleness: sim time stops with its driver).
        self._meter = TickMeter(window=2.0)
        self._last_wall = -math.inf
        self._latency = math.nan
        self._diagnostics = DiagnosticsPublisher(self, self._health)
        self.get_logger().info(
            f"ready: profile {self.profile.name!r}, {self.profile.vision_rate_hz:g} Hz, "
            f"noise {self.profile.vision_noise_deg:g}° / {self.profile.vision_noise_um:g} µm, "
            f"latency {self.profile.vision_latency_s:g} s"
        )

    def _on_truth(self, msg: PoseStamped) -> None:
        stamp = ns_from_stamp(msg.header.stamp)
        if stamp < self._last_stamp:
            # The truth's clock went back: a restarted driver's sim time starts anew.
            # Without a reset every later truth would be "older" and never measured.
            self._delay = DelayLine(self.profile.vision_latency_s)
            self._last_stamp = -1
        position, orientation = pose_from_msg(msg.pose)
        self._delay.push(stamp, (msg.header, position, orientation))

    def _on_timer(self) -> None:
        now = self.get_clock().now().nanoseconds
        newest = self._delay.newest_before(now)
        if newest is None or newest[0] <= self._last_stamp:
            return
        stamp, (header, position, orientation) = newest
        self._last_stamp = stamp
        self._meter.tick(now * 1e-9)
        self._last_wall = time.monotonic()
        self._latency = (now - stamp) * 1e-9
        self._pub.publish(
            measured_msg_from_measurement(self.model.measure(stamp, position, orientation), header)
        )

    def _health(self):
        """The ``/diagnostics`` status of the camera."""
        return [
            camera_health(
                f"{self.get_name()}: camera",
                "camera (simulated)",
                meter=self._meter,
                now=self.get_clock().now().nanoseconds * 1e-9,
                wall_age=time.monotonic() - self._last_wall,
                latency=self._latency,
                nominal_rate=self.profile.vision_rate_hz,
                nominal_latency=self.profile.vision_latency_s,
            )
        ]


def main(args=None) -> int:
    """Console script ``probe-vision-sim`` (``--ros-args -p profile:=realistic``)."""
    return spin_node("probe-vision-sim", VisionSimNode, args, config_errors=DriverConfigError)


if __name__ == "__main__":
    sys.exit(main())
