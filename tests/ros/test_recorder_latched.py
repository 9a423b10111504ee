"""The recorder keeps an event published before the executive's publisher matched it.

Discovery between two processes is asynchronous: a recorder started before the executive
can still be unmatched when a goal's first event goes out (a fresh-clone run lost it so).
The executive's events are transient local (``EVENTS_QOS``) and the recorder subscribes
to them transient local, keeping only what was published after it started. Here the
publisher lives in a second context (its own DDS participant, so matching is as
asynchronous as across processes) and publishes

- ``before``: before the recorder exists (history: delivered on match, must be dropped);
- ``early``: right after the recorder subscribed, before the two have matched;
- ``late``: once matched.

The file must hold exactly ``early`` and ``late``, in that order.
"""

from __future__ import annotations

import json

import pytest

pytestmark = [pytest.mark.ros]

TOPIC = "/latched_test/executive_events"


@pytest.fixture
def publisher_node(ros_context):
    """A node in a second context (a second participant), destroyed after the test."""
    from rclpy.context import Context

    context = Context()
    ros_context.rclpy.init(context=context)
    node = ros_context.rclpy.create_node("latched_events_publisher", context=context)
    try:
        yield node
    finally:
        node.destroy_node()
        context.try_shutdown()


def test_an_event_sent_before_the_match_is_recorded_and_history_is_not(
    ros_context, publisher_node, tmp_path
):
    from rclpy.qos import DurabilityPolicy
    from std_msgs.msg import String

    from probe_cell.mcap_io.reader import iter_decoded_messages
    from probe_cell.recorder import McapRecorder
    from probe_common.ros.interfaces import EVENTS_QOS

    pub = publisher_node.create_publisher(String, TOPIC, EVENTS_QOS)

    def send(name: str) -> None:
        pub.publish(String(data=json.dumps({"event": name})))

    send("before")
    node = ros_context.create_node("latched_recorder")
    path = tmp_path / "events.mcap"
    with open(path, "wb") as fh:
        recorder = McapRecorder(node, fh, {TOPIC: "std_msgs/msg/String"}, diagnostics=False)
        send("early")
        ros_context.wait_for(lambda: pub.get_subscription_count() >= 1, 20, "the match")
        send("late")
        # Reliable and in order per writer, history first: once "late" is in, "before"
        # and "early" have been delivered too.
        ros_context.wait_for(lambda: recorder.message_counts.get(TOPIC, 0) >= 2, 20, "2 events")
        (info,) = node.get_subscriptions_info_by_topic(TOPIC)
        assert info.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
        recorder.close()
    events = [json.loads(m.data)["event"] for _, m in iter_decoded_messages(path, topics=[TOPIC])]
    assert events == ["early", "late"]


def test_a_volatile_publisher_of_the_events_keeps_the_subscription_volatile(ros_context, tmp_path):
    """A volatile publisher (the replay of a file recorded before the events were latched)
    would not match a transient-local subscription: the recorder sees it on the graph and
    subscribes volatile, and records what it sends."""
    from rclpy.qos import DurabilityPolicy
    from std_msgs.msg import String

    from probe_cell.mcap_io.reader import iter_decoded_messages
    from probe_cell.recorder import McapRecorder
    from probe_common.ros.interfaces import TOPIC_QOS

    topic = "/volatile_test/executive_events"
    pub = ros_context.create_node("volatile_events_publisher").create_publisher(
        String, topic, TOPIC_QOS
    )
    node = ros_context.create_node("volatile_recorder")
    ros_context.wait_for(lambda: node.get_publishers_info_by_topic(topic), 20, "the publisher")
    path = tmp_path / "events.mcap"
    with open(path, "wb") as fh:
        recorder = McapRecorder(node, fh, {topic: "std_msgs/msg/String"}, diagnostics=False)
        (info,) = node.get_subscriptions_info_by_topic(topic)
        assert info.qos_profile.durability == DurabilityPolicy.VOLATILE
        ros_context.wait_for(lambda: pub.get_subscription_count() >= 1, 20, "the match")
        pub.publish(String(data=json.dumps({"event": "goal"})))
        ros_context.wait_for(lambda: recorder.message_counts.get(topic, 0) >= 1, 20, "the event")
        recorder.close()
    events = [json.loads(m.data)["event"] for _, m in iter_decoded_messages(path, topics=[topic])]
    assert events == ["goal"]
