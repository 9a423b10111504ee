"""Recordings are rosbag2-complete: QoS on every channel, read back by rosbags and mcap.

A publisher node offers three topics with different, non-default QoS (durability,
deadline, lifespan, liveliness lease); ``McapRecorder`` records them into a file. The
QoS checked is what the publisher was created with, for every policy DDS discovery
carries; history and depth are not carried (a remote endpoint shows ``unknown``/0 on the
ROS graph, and so in rosbag2's own files): those equal the graph's view.
The file is then read

- by ``rosbags`` (an independent, pure-Python rosbag2 implementation) as a rosbag2 MCAP
  storage: every connection's parsed ``offered_qos_profiles`` equal the publisher's QoS,
  and every message is there;
- by the mcap reader: every channel has ``offered_qos_profiles`` (parsed with
  :mod:`probe_cell.rosbag2_qos`, equal again) and ``topic_type_hash``, and the file has
  rosbag2's ``rosbag2`` metadata record;

and replayed: ``probe-replay``'s publishers offer the recorded reliability, durability,
deadline and liveliness (checked on the ROS graph).
"""

from __future__ import annotations

import pytest

#: name, QoS keywords of the publisher (rclpy.qos.QoSProfile)
TOPICS = {
    "/qos_latched": dict(depth=7, durability="TRANSIENT_LOCAL", deadline_s=2.0),
    "/qos_volatile": dict(depth=3, durability="VOLATILE", lifespan_s=5.0),
    "/qos_lease": dict(depth=10, durability="VOLATILE", lease_s=4.0),
}
#: What the unset durations are given (explicitly: "unspecified" would be the
#: middleware's choice, not the publisher's).
DEFAULT_DURATION_S = 1000.0
MESSAGES = 5


def _profile(spec):
    from rclpy.duration import Duration
    from rclpy.qos import (
        DurabilityPolicy,
        HistoryPolicy,
        LivelinessPolicy,
        QoSProfile,
        ReliabilityPolicy,
    )

    kwargs = {
        "deadline": Duration(seconds=spec.get("deadline_s", DEFAULT_DURATION_S)),
        "lifespan": Duration(seconds=spec.get("lifespan_s", DEFAULT_DURATION_S)),
        "liveliness": LivelinessPolicy.AUTOMATIC,
        "liveliness_lease_duration": Duration(seconds=spec.get("lease_s", DEFAULT_DURATION_S)),
    }
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=spec["depth"],
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy[spec["durability"]],
        **kwargs,
    )


@pytest.fixture
def recording(ros_context, ros_import, tmp_path):
    """Record the three topics; yield (path, {topic: the publisher's offered QoSProfile})."""
    ros_import("probe_msgs.msg")
    from geometry_msgs.msg import PoseStamped

    from probe_cell.recorder import McapRecorder

    pub_node = ros_context.create_node("qos_publisher")
    publishers = {
        topic: pub_node.create_publisher(PoseStamped, topic, _profile(spec))
        for topic, spec in TOPICS.items()
    }
    rec_node = ros_context.create_node("qos_recorder")
    path = tmp_path / "run.mcap"
    with open(path, "wb") as fh:
        recorder = McapRecorder(
            rec_node, fh, {topic: "geometry_msgs/msg/PoseStamped" for topic in TOPICS}
        )
        ros_context.wait_for(
            lambda: all(p.get_subscription_count() > 0 for p in publishers.values()),
            20.0,
            message="recorder discovery",
        )
        for i in range(MESSAGES):
            for pub in publishers.values():
                msg = PoseStamped()
                msg.header.frame_id = "world"
                msg.header.stamp.sec = 1000 + i
                msg.pose.position.x = float(i)
                pub.publish(msg)
        ros_context.wait_for(
            lambda: all(recorder.message_counts[t] == MESSAGES for t in TOPICS),
            20.0,
            message="all messages recorded",
        )
        # What the graph says the publishers offer (the middleware's view, as rosbag2 reads it).
        offered = {
            topic: rec_node.get_publishers_info_by_topic(topic)[0].qos_profile for topic in TOPICS
        }
        recorder.close()
    return path, offered


def _same_policies(a, b, *, lifespan: bool = True) -> None:
    """Two QoSProfiles agree on every policy DDS discovery carries (``lifespan``: also
    on the lifespan, which a replay keeps too but rosbag2 does not compare)."""
    for name in ("reliability", "durability", "liveliness"):
        assert getattr(a, name) == getattr(b, name), name
    for name in ["deadline", "liveliness_lease_duration"] + (["lifespan"] if lifespan else []):
        assert getattr(a, name).nanoseconds == getattr(b, name).nanoseconds, name


def test_rosbags_reads_the_qos_of_every_channel(recording):
    import rosbags.rosbag2 as rosbags
    from rosbags.interfaces import ConnectionExtRosbag2

    path, offered = recording
    with rosbags.Reader(path) as reader:
        connections = {c.topic: c for c in reader.connections}
        assert set(connections) == set(TOPICS)
        for topic, conn in connections.items():
            assert conn.msgtype == "geometry_msgs/msg/PoseStamped"
            assert conn.msgcount == MESSAGES
            assert isinstance(conn.ext, ConnectionExtRosbag2)
            assert conn.ext.serialization_format == "cdr"
            (qos,) = conn.ext.offered_qos_profiles
            graph, made = offered[topic], _profile(TOPICS[topic])
            assert (qos.history.name, qos.depth) == (graph.history.name, graph.depth)
            for want in (graph, made):
                assert qos.reliability.name == want.reliability.name == "RELIABLE"
                assert qos.durability.name == want.durability.name == TOPICS[topic]["durability"]
                assert qos.liveliness.name == want.liveliness.name
                for name in ("deadline", "lifespan", "liveliness_lease_duration"):
                    got = getattr(qos, name)
                    ns = got.sec * 1_000_000_000 + got.nsec
                    assert ns == getattr(want, name).nanoseconds, name
        raw = list(reader.messages())
        assert len(raw) == MESSAGES * len(TOPICS)


def test_mcap_reader_sees_rosbag2_metadata(recording):
    from mcap.reader import make_reader

    from probe_cell.recorder import qos_profile_from_record
    from probe_cell.rosbag2_qos import parse_offered_qos_profiles

    path, offered = recording
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert reader.get_header().profile == "ros2"
        for channel in summary.channels.values():
            meta = channel.metadata
            assert set(meta) >= {"offered_qos_profiles", "topic_type_hash"}
            assert meta["topic_type_hash"].startswith("RIHS01_")
            (record,) = parse_offered_qos_profiles(meta["offered_qos_profiles"])
            assert (record.history, record.depth) == (
                offered[channel.topic].history.name.lower(),
                offered[channel.topic].depth,
            )
            recorded = qos_profile_from_record(record, depth=1)
            _same_policies(recorded, offered[channel.topic])
            _same_policies(recorded, _profile(TOPICS[channel.topic]))
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    assert metadata["rosbag2"]["ROS_DISTRO"]
    assert metadata["probe_cell.run"]["clock"] == "system"


def test_replay_offers_the_recorded_qos(recording, ros_context):
    from probe_cell.replay import Replayer

    path, offered = recording
    node = ros_context.create_node("qos_replay")
    replayer = Replayer(node, path, qos_depth=50)
    probe = ros_context.create_node("qos_probe")
    for topic in TOPICS:
        ros_context.wait_for(
            lambda t=topic: any(
                i.node_name == "qos_replay" for i in probe.get_publishers_info_by_topic(t)
            ),
            20.0,
            message=f"the replay publisher of {topic}",
        )
        (info,) = [
            i for i in probe.get_publishers_info_by_topic(topic) if i.node_name == "qos_replay"
        ]
        _same_policies(info.qos_profile, _profile(TOPICS[topic]))
        assert replayer.topic_qos[topic].durability == offered[topic].durability
