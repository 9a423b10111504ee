"""The closed loop's nodes in one private rclpy context.

The camera (``probe-vision-sim``) turns ground-truth poses into measured ones: late by
the profile's latency, stamped with the truth's stamp, within its noise, with its
covariance. An ``ideal`` driver has no disturbance model and no ``/disturbances`` topic;
a ``realistic`` one has both.
"""

from __future__ import annotations

import math
import uuid

import numpy as np
import pytest
from helpers.imports import require_module
from scipy.spatial.transform import Rotation

interfaces = require_module("probe_common.ros.interfaces")

pytestmark = pytest.mark.ros


def test_the_camera_measures_the_truth_late_noisy_and_with_covariance(ros_context, ros_import):
    ros_import("probe_msgs.msg")
    from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped

    from probe_driver_sim.disturbances import load_profile
    from probe_driver_sim.vision_node import VisionSimNode

    ns = f"/v{uuid.uuid4().hex[:8]}"
    profile = load_profile("realistic")
    from rclpy.parameter import Parameter

    camera = VisionSimNode(
        context=ros_context.context,
        namespace=ns,
        parameter_overrides=[Parameter("profile", value="realistic")],
    )
    ros_context.nodes.append(camera)
    ros_context.executor.add_node(camera)
    node = ros_context.create_node("truth_source", namespace=ns)
    pub = node.create_publisher(PoseStamped, interfaces.OBJECT_POSE_TOPIC, interfaces.TOPIC_QOS)
    got: list = []
    received: list[int] = []

    def on_measured(msg) -> None:
        got.append(msg)
        received.append(node.get_clock().now().nanoseconds)

    node.create_subscription(
        PoseWithCovarianceStamped, interfaces.OBJECT_POSE_MEASURED_TOPIC, on_measured, 50
    )
    truth_q = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_quat()
    sent: dict[tuple[int, int], float] = {}

    def publish() -> None:
        msg = PoseStamped()
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.header.frame_id = "world"
        msg.pose.position.x = 1e-5  # 10 µm
        msg.pose.orientation.x, msg.pose.orientation.y = truth_q[0], truth_q[1]
        msg.pose.orientation.z, msg.pose.orientation.w = truth_q[2], truth_q[3]
        sent[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = node.get_clock().now().nanoseconds
        pub.publish(msg)

    node.create_timer(0.01, publish)
    ros_context.wait_for(lambda: len(got) >= 20, 30, "20 measurements")
    errors = []
    for m in got:
        key = (m.header.stamp.sec, m.header.stamp.nanosec)
        assert key in sent  # stamped with a truth's stamp: when the image was taken
        q = m.pose.pose.orientation
        errors.append(
            (
                Rotation.from_quat([q.x, q.y, q.z, q.w]).inv() * Rotation.from_quat(truth_q)
            ).magnitude()
        )
        assert abs(m.pose.pose.position.x - 1e-5) < 5 * profile.vision_noise_um * 1e-6
        cov = np.array(m.pose.covariance).reshape(6, 6)
        assert cov[3, 3] == pytest.approx(math.radians(profile.vision_noise_deg) ** 2)
    # noise of σ per axis: the angle's RMS is σ·√3
    rms = math.degrees(float(np.sqrt(np.mean(np.square(errors)))))
    assert 0.3 * profile.vision_noise_deg < rms < 3 * profile.vision_noise_deg
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in got]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
    # late: each measurement arrives at least the latency after its image was taken
    latency_ns = profile.vision_latency_s * 1e9
    assert all(r - s >= latency_ns for r, s in zip(received, stamps, strict=True))


@pytest.mark.parametrize("profile", ["ideal", "realistic"])
def test_only_a_disturbed_driver_has_a_disturbance_model_and_topic(
    ros_context, ros_import, profile
):
    ros_import("probe_msgs.msg")
    from rclpy.parameter import Parameter

    from probe_driver_sim.node import DriverSimNode

    driver = DriverSimNode(
        context=ros_context.context,
        namespace=f"/d{uuid.uuid4().hex[:8]}",
        parameter_overrides=[Parameter("profile", value=profile), Parameter("seed", value=5)],
    )
    try:
        has_model = driver.driver.disturbances is not None
        assert has_model == (profile != "ideal")
        ros_context.wait_for(
            lambda: any(n.endswith("/tip_poses") for n, _ in driver.get_topic_names_and_types()),
            10,
            "the driver's topics",
        )
        names = {n for n, _ in driver.get_topic_names_and_types() if driver.get_namespace() in n}
        assert any(n.endswith("/disturbances") for n in names) == (profile != "ideal"), names
    finally:
        driver.destroy_node()
