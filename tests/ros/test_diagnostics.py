"""/diagnostics from the nodes (in-process ROS): statuses arrive at about 1 Hz in
diagnostic_updater's form, and a fault moves the level: a stalled control loop, a
recorder queue that overflowed, a camera whose input stopped."""

from __future__ import annotations

import io
import time
import uuid

import pytest

from probe_common.health import Level

pytestmark = pytest.mark.ros


def _listen(ros_context):
    """A /diagnostics subscriber; returns the list of (receive time, status) it fills."""
    from diagnostic_msgs.msg import DiagnosticArray

    got: list = []
    node = ros_context.create_node(f"diag_listener_{uuid.uuid4().hex[:6]}")
    node.create_subscription(
        DiagnosticArray,
        "/diagnostics",
        lambda m: got.extend((time.monotonic(), s) for s in m.status),
        100,
    )
    return got


def _latest(got, name: str, since: float = 0.0):
    matches = [s for t, s in got if s.name == name and t >= since]
    return matches[-1] if matches else None


def _level(got, name: str, since: float = 0.0) -> int | None:
    s = _latest(got, name, since)
    return None if s is None else s.level[0]


def _values(status) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def test_driver_reports_a_stalled_control_loop(ros_context, ros_import):
    ros_import("probe_msgs.msg")

    from probe_driver_sim.node import DriverSimNode

    name = f"drv_{uuid.uuid4().hex[:6]}"
    got = _listen(ros_context)
    driver = DriverSimNode(node_name=name, context=ros_context.context, namespace=f"/{name}")
    ros_context.nodes.append(driver)
    ros_context.executor.add_node(driver)
    loop = f"{name}: control loop"
    # OK, or WARN (late) on a loaded machine: ticking either way
    running = (Level.OK, Level.WARN)
    ros_context.wait_for(lambda: _level(got, loop) in running, 30, "a running loop")
    status = _latest(got, loop)
    assert status.hardware_id == "probe stages (simulated)"
    values = _values(status)
    # the figures agree with each other (their values are load, not asserted: benchmarks)
    assert float(values["period_ms"]) > 0 and int(values["ticks"]) > 0, values
    assert float(values["rate_hz"]) == pytest.approx(1e3 / float(values["period_ms"]), rel=1e-4), (
        values
    )
    stages = _latest(got, f"{name}: stages")
    assert stages is not None and _values(stages)["lifecycle"] == "active"
    assert _values(stages)["state"] == "idle"

    driver._timer.cancel()  # the fault: the control loop stops ticking
    t_stall = time.monotonic()
    ros_context.wait_for(lambda: _level(got, loop, t_stall) == Level.ERROR, 20, "an ERROR loop")
    assert "stalled" in _latest(got, loop, t_stall).message

    driver._timer.reset()
    t_back = time.monotonic()
    ros_context.wait_for(lambda: _level(got, loop, t_back + 2.5) in running, 30, "the loop back")


def test_recorder_reports_a_full_queue_and_drops(ros_context, ros_import):
    ros_import("probe_msgs.msg")
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from probe_cell.recorder import McapRecorder

    topic = f"/burst_{uuid.uuid4().hex[:6]}"
    got = _listen(ros_context)
    rec_name = f"rec_{uuid.uuid4().hex[:6]}"
    rec_node = ros_context.rclpy.create_node(rec_name, context=ros_context.context)
    # The recorder's executor is spun only when the test says: a stalled recorder.
    rec_exec = SingleThreadedExecutor(context=ros_context.context)
    rec_exec.add_node(rec_node)
    pub_node = ros_context.create_node(f"burst_pub_{uuid.uuid4().hex[:6]}")
    pub = pub_node.create_publisher(
        String, topic, QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)
    )
    name = f"{rec_name}: recorder"
    try:
        recorder = McapRecorder(
            rec_node, io.BytesIO(), topics={topic: "std_msgs/msg/String"}, qos_depth=50
        )

        def spin_both(condition, timeout, what):
            deadline = time.monotonic() + timeout
            while not condition():
                assert time.monotonic() < deadline, f"timed out waiting for {what}"
                rec_exec.spin_once(timeout_sec=0.02)
                ros_context.executor.spin_once(timeout_sec=0.02)

        spin_both(lambda: pub.get_subscription_count() > 0, 20, "the recorder's subscription")
        for k in range(5):
            pub.publish(String(data=f"warm-up {k}"))
        spin_both(lambda: recorder.message_counts[topic] >= 5, 20, "the warm-up messages")
        spin_both(lambda: _level(got, name) == Level.OK, 20, "an OK recorder")
        # The fault: 600 messages while the recorder does not run (its queue holds 50).
        for k in range(600):
            pub.publish(String(data=f"burst {k}"))
        assert pub.wait_for_all_acked(timeout=ros_context.rclpy.duration.Duration(seconds=20))
        t_burst = time.monotonic()

        def since_burst():
            return [s for t, s in got if s.name == name and t >= t_burst]

        def seen(text):
            return any(s.level[0] == Level.ERROR and text in s.message for s in since_burst())

        # The backlog is taken over a few reports: one says what was dropped, one (the
        # same or a later one) that the queue was full when its last messages came in.
        spin_both(lambda: seen("dropped") and seen("queue full"), 20, "ERROR statuses")
        values = [_values(s) for s in since_burst()]
        assert max(int(v["dropped_messages"]) for v in values) >= 500, values
        assert max(int(v["queue_depth"]) for v in values) >= 45, values
        spin_both(lambda: _level(got, name, time.monotonic() - 0.1) == Level.OK, 20, "OK again")
        recorder.close()
    finally:
        rec_exec.shutdown()
        rec_node.destroy_node()


def test_camera_goes_stale_when_its_input_stops(ros_context, ros_import):
    ros_import("probe_msgs.msg")
    from geometry_msgs.msg import PoseStamped

    from probe_driver_sim.vision_node import VisionSimNode

    name = f"cam_{uuid.uuid4().hex[:6]}"
    ns = f"/{name}"
    got = _listen(ros_context)
    camera = VisionSimNode(node_name=name, context=ros_context.context, namespace=ns)
    ros_context.nodes.append(camera)
    ros_context.executor.add_node(camera)
    source = ros_context.create_node(f"truth_{uuid.uuid4().hex[:6]}", namespace=ns)
    truth = source.create_publisher(PoseStamped, "object_pose", 10)
    status_name = f"{name}: camera"
    ros_context.wait_for(
        lambda: _level(got, status_name) == Level.STALE, 20, "no object yet: stale"
    )
    feeding = {"on": True}

    def feed():
        if feeding["on"]:
            msg = PoseStamped()
            msg.header.stamp = source.get_clock().now().to_msg()
            msg.pose.orientation.w = 1.0
            truth.publish(msg)

    source.create_timer(1 / 60, feed)
    t_fed = time.monotonic()
    ros_context.wait_for(
        lambda: _level(got, status_name, t_fed + 1.5) == Level.OK, 30, "an OK camera"
    )
    values = _values(_latest(got, status_name))
    assert 15 < float(values["rate_hz"]) < 45, values  # 30 Hz nominal
    feeding["on"] = False  # the fault: the driver's ground truth stops
    t_stop = time.monotonic()
    ros_context.wait_for(
        lambda: _level(got, status_name, t_stop) == Level.STALE, 20, "a stale camera"
    )
    assert "no measurement for" in _latest(got, status_name, t_stop).message
