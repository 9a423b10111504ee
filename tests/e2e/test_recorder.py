"""MCAP recorder against live ROS publishers (in-process and as a separate process).

In-process: a publisher node and the recorder share a private context; what comes back
through the mcap reader + mcap_ros2 decoder is compared with what was published, message
by message, and the stored bytes with ``rclpy.serialization.serialize_message`` (the
recorder must not re-serialise). Cross-process: SIGTERM must leave a complete file,
SIGKILL a file from which ``probe-mcap-recover`` gets back all but the last chunk.
"""

from __future__ import annotations

import io
import json
import os
import signal
import time

import pytest
from helpers.imports import require_module
from mcap.reader import make_reader

from probe_cell.errors import RecordingError
from probe_cell.mcap_io.reader import (
    iter_decoded_messages,
    iter_raw_messages,
    read_attachments,
    read_metadata,
)
from probe_cell.mcap_io.recover import recover
from probe_cell.rosbag2_qos import parse_offered_qos_profiles

interfaces = require_module("probe_common.ros.interfaces")

pytestmark = pytest.mark.ros

N = 25  # messages per topic in the round trip


@pytest.fixture
def msgs(ros_import):
    """Message modules (skips without rclpy / probe_msgs)."""
    ros_import("rclpy")
    return {
        "probe": ros_import("probe_msgs.msg"),
        "geometry": ros_import("geometry_msgs.msg"),
        "sensor": ros_import("sensor_msgs.msg"),
        "visualization": ros_import("visualization_msgs.msg"),
        "serialization": ros_import("rclpy.serialization"),
    }


def _sample(msgs, topic: str, i: int):
    """The i-th message published on a cell topic; every field of interest depends on i."""
    g, p, s = msgs["geometry"], msgs["probe"], msgs["sensor"]
    if topic == "/tip_poses":
        m = g.PoseArray(poses=[g.Pose() for _ in range(4)])
        for k, pose in enumerate(m.poses):
            pose.position.x, pose.position.y, pose.position.z = 1e-6 * i, 2e-6 * k, -3e-6 * i * k
    elif topic == "/joint_states":
        m = s.JointState(name=[f"p{k}_{a}" for k in range(1, 5) for a in "xyz"])
        m.position = [float(i + j) for j in range(12)]
    elif topic == "/object_pose":
        m = g.PoseStamped()
        m.pose.position.z = 1e-6 * i
        m.pose.orientation.z, m.pose.orientation.w = 0.6, 0.8
    elif topic == "/execution_status":
        m = p.ExecutionStatus(state=1, plan_id="plan-a", step_index=i, step_count=N, progress=i / N)
    elif topic == "/scene":
        v = msgs["visualization"]
        marker = v.Marker(ns="tips", id=i, type=v.Marker.SPHERE_LIST, text=f"scene {i}")
        marker.points = [g.Point(x=1e-6 * i, y=float(k)) for k in range(4)]
        marker.header.stamp.sec, marker.header.stamp.nanosec = 1000 + i, 500
        marker.header.frame_id = "world"
        return v.MarkerArray(markers=[marker])  # (a MarkerArray has no header of its own)
    elif topic == "/diagnostics":
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        m = DiagnosticArray(
            status=[
                DiagnosticStatus(
                    level=bytes([i % 4]),
                    name="node: part",
                    hardware_id="hw",
                    message=f"status {i}",
                    values=[KeyValue(key="i", value=str(i))],
                )
            ]
        )
    elif topic == "/clock":
        from rosgraph_msgs.msg import Clock

        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = 1000 + i, 500
        return clock  # (no header either)
    else:
        m = p.ManipulationPlan(plan_id=f"plan-{i}", object_name="cube", mesh_uri="cube.stl")
        m.plan_json = json.dumps({"format": "probe-plan/1", "object": {"name": "cube"}, "i": i})
        m.start_grasp = [1, 2, 3, 0]
    m.header.stamp.sec, m.header.stamp.nanosec = 1000 + i, 500
    m.header.frame_id = "world"
    return m


def _check_decoded(topic: str, decoded, i: int) -> None:
    if topic == "/scene":
        (marker,) = decoded.markers
        assert (marker.header.stamp.sec, marker.header.stamp.nanosec) == (1000 + i, 500)
        assert marker.id == i and marker.text == f"scene {i}" and len(marker.points) == 4
        assert marker.points[3].y == 3.0 and marker.points[0].x == 1e-6 * i
        return
    if topic == "/clock":
        assert (decoded.clock.sec, decoded.clock.nanosec) == (1000 + i, 500)
        return
    assert (decoded.header.stamp.sec, decoded.header.stamp.nanosec) == (1000 + i, 500)
    if topic == "/tip_poses":
        assert [p.position.x for p in decoded.poses] == [1e-6 * i] * 4
        assert decoded.poses[3].position.z == -3e-6 * i * 3
    elif topic == "/joint_states":
        assert list(decoded.position) == [float(i + j) for j in range(12)]
        assert decoded.name[11] == "p4_z"
    elif topic == "/object_pose":
        assert decoded.pose.position.z == 1e-6 * i and decoded.pose.orientation.w == 0.8
    elif topic == "/execution_status":
        assert decoded.step_index == i and decoded.progress == i / N
    elif topic == "/diagnostics":
        (status,) = decoded.status
        assert status.level == i % 4 and status.message == f"status {i}"
        assert [(kv.key, kv.value) for kv in status.values] == [("i", str(i))]
    else:
        assert decoded.plan_id == f"plan-{i}" and json.loads(decoded.plan_json)["i"] == i


def test_round_trip_of_every_cell_topic(ros_context, msgs):
    from probe_cell.recorder import CELL_TOPICS, McapRecorder, message_class, recording_qos

    deserialize = msgs["serialization"].deserialize_message
    recorder_node = ros_context.create_node("recorder_under_test")
    source = ros_context.create_node("cell_publisher")
    out = io.BytesIO()
    recorder = McapRecorder(
        recorder_node,
        out,
        run_metadata={"object": "cube", "parameters": json.dumps({"mu": 0.3}), "operator": "ci"},
        chunk_size=8 * 1024,
        diagnostics=False,  # its own /diagnostics would add to the N sent here
    )
    publishers = {
        topic: source.create_publisher(message_class(t), topic, recording_qos(100))
        for topic, t in CELL_TOPICS.items()
    }
    # A second raw subscriber sees the wire bytes: the recording must hold exactly those
    # (serialize_message's own output may differ in trailing padding, so it is no oracle).
    wire: dict[str, list[bytes]] = {topic: [] for topic in CELL_TOPICS}
    for topic, t in CELL_TOPICS.items():
        source.create_subscription(
            message_class(t), topic, wire[topic].append, recording_qos(100), raw=True
        )
    ros_context.wait_for(
        lambda: all(p.get_subscription_count() >= 2 for p in publishers.values()),
        10.0,
        "the recorder's and the wire probe's subscriptions to match",
    )
    sent: dict[str, list] = {topic: [] for topic in CELL_TOPICS}
    for i in range(N):
        for topic, pub in publishers.items():
            msg = _sample(msgs, topic, i)
            pub.publish(msg)
            sent[topic].append(msg)
        ros_context.executor.spin_once(timeout_sec=0)
    ros_context.wait_for(
        lambda: (
            all(n == N for n in recorder.message_counts.values())
            and all(len(w) == N for w in wire.values())
        ),
        10.0,
        f"{N} messages on each topic",
    )
    latest = {topic: recorder.latest_publish_ns(topic) for topic in CELL_TOPICS}
    counts = recorder.close()
    assert counts == dict.fromkeys(CELL_TOPICS, N)
    data = out.getvalue()
    newest = {
        t: max(r.publish_time_ns for r in iter_raw_messages(data) if r.topic == t)
        for t in CELL_TOPICS
    }
    assert latest == newest  # what probe-cell waits on before closing
    assert recorder.latest_publish_ns("/not_recorded") is None

    got: dict[str, list] = {topic: [] for topic in CELL_TOPICS}
    for record, decoded in iter_decoded_messages(data):
        got[record.topic].append((record, decoded))
        assert record.schema_name == CELL_TOPICS[record.topic]
        # publish_time is the header stamp (for a message without one, like MarkerArray,
        # the DDS source timestamp: just before the receive time); log_time the receive
        # time (wall clock, now-ish).
        if record.topic in ("/scene", "/clock"):
            assert 0 <= record.log_time_ns - record.publish_time_ns < 10 * 10**9
        else:
            assert record.publish_time_ns == (1000 + len(got[record.topic]) - 1) * 10**9 + 500
        assert abs(record.log_time_ns - time.time_ns()) < 60 * 10**9
    for topic in CELL_TOPICS:
        assert len(got[topic]) == N, topic
        # Reliable QoS from one publisher: in order, and the bytes exactly as on the wire.
        assert [r.data for r, _ in got[topic]] == wire[topic], topic
        cls = message_class(CELL_TOPICS[topic])
        assert [deserialize(r.data, cls) for r, _ in got[topic]] == sent[topic], topic
        for i, (_, decoded) in enumerate(got[topic]):
            _check_decoded(topic, decoded, i)

    meta = dict((name, m) for name, m in read_metadata(data) if name != "probe_cell.plan")
    run = meta["probe_cell.run"]
    assert run["object"] == "cube" and run["operator"] == "ci" and run["host"]
    assert json.loads(run["parameters"]) == {"mu": 0.3}
    assert json.loads(run["topics"]) == list(CELL_TOPICS)
    assert json.loads(meta["probe_cell.stop"]["message_counts"]) == dict.fromkeys(CELL_TOPICS, N)
    plans = [m for name, m in read_metadata(data) if name == "probe_cell.plan"]
    assert [m["plan_id"] for m in plans] == [f"plan-{i}" for i in range(N)]
    assert plans[3]["object"] == "cube" and json.loads(plans[3]["plan_json"])["i"] == 3
    attachments = read_attachments(data)
    assert [a[0] for a in attachments] == [f"plan/plan-{i}.json" for i in range(N)]
    assert {a[1] for a in attachments} == {"application/json"}
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary.statistics.message_count == N * len(CELL_TOPICS)
    # rosbag2's channel metadata: the publisher's QoS (reliable, volatile) on every channel.
    for channel in summary.channels.values():
        (qos,) = parse_offered_qos_profiles(channel.metadata["offered_qos_profiles"])
        assert (qos.reliability, qos.durability) == ("reliable", "volatile"), channel.topic
    assert meta["rosbag2"]["ROS_DISTRO"] and run["clock"] == "system"
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert len(summary.schemas) == len(CELL_TOPICS)  # one per type (every topic has its own)


def test_unknown_type_is_resolved_from_the_graph(ros_context, msgs):
    from probe_cell.recorder import McapRecorder

    std_msgs = require_module("std_msgs.msg")
    recorder_node = ros_context.create_node("recorder_graph")
    source = ros_context.create_node("chatter")
    out = io.BytesIO()
    recorder = McapRecorder(recorder_node, out, {"/chatter": None}, discovery_period_s=0.1)
    assert recorder.pending_topics == ["/chatter"]
    pub = source.create_publisher(std_msgs.String, "/chatter", 10)
    ros_context.wait_for(lambda: pub.get_subscription_count() >= 1, 10.0, "discovery of /chatter")
    assert recorder.topic_types == {"/chatter": "std_msgs/msg/String"}
    for i in range(5):
        pub.publish(std_msgs.String(data=f"hello {i}"))
    ros_context.wait_for(lambda: recorder.message_counts["/chatter"] == 5, 10.0, "5 strings")
    recorder.close()
    assert [m.data for _, m in iter_decoded_messages(out.getvalue())] == [
        f"hello {i}" for i in range(5)
    ]


def test_recorder_refuses_relative_topics(ros_context, msgs):
    from probe_cell.recorder import McapRecorder

    node = ros_context.create_node("recorder_bad")
    with pytest.raises(RecordingError, match="topic names must be absolute, got 'tip_poses'"):
        McapRecorder(node, io.BytesIO(), ["tip_poses"])


# -- separate process: SIGTERM and SIGKILL ----------------------------------------------------


def _stream_until_signal(ros_context, msgs, python_process, tmp_path, sig: int):
    """Run ``probe-recorder`` in a child, publish numbered tip poses, signal it mid-stream.

    The stream: ~200 Hz for 1 s, a pause until every chunk so far is on disk (older than
    the 0.2 s flush interval, the recorder has written it out), then a burst of 20
    messages, the signal, and 20 more. Returns (path, messages before the burst, messages
    before the signal, child).
    """
    g = msgs["geometry"]
    from probe_cell.recorder import recording_qos

    path = tmp_path / "run.mcap"
    child = python_process(
        [
            "-m",
            "probe_cell.recorder",
            "--output",
            str(path),
            "--topics",
            "/tip_poses",
            "--flush-interval",
            "0.2",
            "--metadata",
            "object=cube",
        ]
    )
    node = ros_context.create_node("tip_source")
    pub = node.create_publisher(
        g.PoseArray, interfaces.absolute(interfaces.TIP_POSES_TOPIC), recording_qos(1000)
    )
    ros_context.wait_for(
        lambda: pub.get_subscription_count() >= 1 or not child.alive(),
        20.0,
        "the recorder process to subscribe",
    )
    assert child.alive(), child.output()
    published = 0

    def publish() -> None:
        nonlocal published
        msg = g.PoseArray(poses=[g.Pose() for _ in range(4)])
        msg.header.stamp.sec, msg.header.frame_id = published + 1, str(published)
        pub.publish(msg)
        published += 1

    start = time.monotonic()
    while time.monotonic() - start < 1.0:
        publish()
        ros_context.executor.spin_once(timeout_sec=0.005)
    before_burst = published
    # Every chunk so far must be on disk before the burst (the recorder closes a chunk
    # once it is older than the 0.2 s flush interval): wait until a recovery of the file
    # as it stands holds every message sent so far.
    ros_context.wait_for(
        lambda: _messages_on_disk(path) >= before_burst,
        20.0,
        "every message before the burst to be on disk",
    )
    for _ in range(20):
        publish()
    at_signal = published
    os.kill(child.popen.pid, sig)
    for _ in range(20):
        publish()
    child.popen.wait(timeout=15)
    return path, before_burst, at_signal, child


def _messages_on_disk(path) -> int:
    """Messages in the complete chunks of ``path`` as it stands (what a crash would keep)."""
    return recover(path.read_bytes(), io.BytesIO()).messages


def _indices(source) -> list[int]:
    return [int(m.header.frame_id) for _, m in iter_decoded_messages(source)]


def test_sigterm_leaves_a_complete_file(ros_context, msgs, python_process, tmp_path):
    path, before_burst, at_signal, child = _stream_until_signal(
        ros_context, msgs, python_process, tmp_path, signal.SIGTERM
    )
    assert child.popen.returncode == 0, child.output()
    assert "probe-recorder: wrote" in child.output()
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None  # summary and footer written
    indices = _indices(path)
    assert summary.statistics.message_count == len(indices)
    # Nothing lost: a gap-free prefix holding at least everything sent before the burst
    # (burst messages may still be in flight when the signal lands).
    assert indices == list(range(len(indices)))
    assert len(indices) >= before_burst, (len(indices), before_burst, at_signal)
    names = [name for name, _ in read_metadata(path)]
    assert names[:2] == ["rosbag2", "probe_cell.run"] and names[-1] == "probe_cell.stop"


def test_sigkill_leaves_a_file_recover_repairs(ros_context, msgs, python_process, tmp_path):
    path, before_burst, at_signal, child = _stream_until_signal(
        ros_context, msgs, python_process, tmp_path, signal.SIGKILL
    )
    assert child.popen.returncode == -signal.SIGKILL
    with pytest.raises(RecordingError, match="probe-mcap-recover"):
        list(iter_raw_messages(path))  # no footer: unreadable as such
    fixed = tmp_path / "fixed.mcap"
    fixer = python_process(["-m", "probe_cell.mcap_io.recover", str(path), str(fixed)])
    assert fixer.popen.wait(timeout=30) == 0, fixer.output()
    assert "recovered" in fixer.output()
    indices = _indices(fixed)
    # Everything that had been written out as chunks (all of it before the burst) comes
    # back, gap-free; only the chunk open at the kill (the burst) may be missing.
    assert indices == list(range(len(indices)))
    assert before_burst <= len(indices) <= at_signal, (len(indices), before_burst, at_signal)
    assert [name for name, _ in read_metadata(fixed)][:2] == ["rosbag2", "probe_cell.run"]
