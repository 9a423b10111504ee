"""Replay: the recorded stream comes out again, same count, same bytes, recorded timing."""

from __future__ import annotations

import io
import signal
import threading
import time

import numpy as np
import pytest
from helpers.ros import wait_for

from probe_cell.errors import RecordingError
from probe_cell.mcap_io.writer import CdrMcapWriter

pytestmark = pytest.mark.ros

N_TIPS = 50
N_STATUS = 10
SPACING_NS = 20_000_000  # 50 Hz recording: 1 s of tips
T0_NS = 1_800_000_000 * 10**9


@pytest.fixture
def ros_msgs(ros_import):
    ros_import("rclpy")
    return {
        "geometry": ros_import("geometry_msgs.msg"),
        "probe": ros_import("probe_msgs.msg"),
        "serialization": ros_import("rclpy.serialization"),
    }


def _recording(ros_msgs) -> tuple[bytes, list[bytes], list[bytes]]:
    """A 1 s recording of numbered tip poses (50 Hz) and status messages (10 Hz)."""
    g, p = ros_msgs["geometry"], ros_msgs["probe"]
    serialize = ros_msgs["serialization"].serialize_message
    tips, statuses = [], []
    buf = io.BytesIO()
    with CdrMcapWriter(buf, chunk_size=4096) as writer:
        writer.add_channel("/tip_poses", "geometry_msgs/msg/PoseArray")
        writer.add_channel("/execution_status", "probe_msgs/msg/ExecutionStatus")
        for i in range(N_TIPS):
            msg = g.PoseArray(poses=[g.Pose() for _ in range(4)])
            msg.header.frame_id = str(i)
            msg.poses[2].position.y = 1e-6 * i
            tips.append(serialize(msg))
            writer.write("/tip_poses", tips[-1], T0_NS + i * SPACING_NS)
            if i % 5 == 0:
                status = p.ExecutionStatus(state=1, step_index=i // 5, message=f"s{i}")
                statuses.append(serialize(status))
                writer.write("/execution_status", statuses[-1], T0_NS + i * SPACING_NS + 1)
    return buf.getvalue(), tips, statuses


def _collect(ros_context, topic, cls, qos):
    received: list[tuple[float, bytes]] = []
    node = ros_context.create_node(f"sink_{topic.strip('/')}")
    node.create_subscription(
        cls, topic, lambda data: received.append((time.monotonic(), data)), qos, raw=True
    )
    return received


def test_replay_reproduces_the_stream_with_its_timing(ros_context, ros_msgs):
    from probe_cell.recorder import recording_qos
    from probe_cell.replay import Replayer

    data, tips, statuses = _recording(ros_msgs)
    got_tips = _collect(ros_context, "/tip_poses", ros_msgs["geometry"].PoseArray, recording_qos())
    got_status = _collect(
        ros_context, "/execution_status", ros_msgs["probe"].ExecutionStatus, recording_qos()
    )
    node = ros_context.create_node("replayer")
    replayer = Replayer(node, data)
    assert replayer.message_count == N_TIPS + N_STATUS
    assert replayer.duration_s == pytest.approx((N_TIPS - 1) * SPACING_NS / 1e9, abs=1e-6)
    assert replayer.topic_types == {
        "/tip_poses": "geometry_msgs/msg/PoseArray",
        "/execution_status": "probe_msgs/msg/ExecutionStatus",
    }
    ros_context.wait_for(lambda: replayer.wait_for_subscribers(0.0), 10.0, "subscribers")

    rate = 2.0
    result = {}
    worker = threading.Thread(target=lambda: result.update(report=replayer.play(rate=rate)))
    worker.start()
    ros_context.wait_for(
        lambda: len(got_tips) == N_TIPS and len(got_status) == N_STATUS and not worker.is_alive(),
        15.0,
        "the replayed stream",
    )
    worker.join()
    assert replayer.flush(5.0)  # every message acknowledged by our reliable readers
    report = result["report"]
    assert report.published == N_TIPS + N_STATUS and report.passes == 1
    # Same bytes, same order.
    assert [d for _, d in got_tips] == tips
    assert [d for _, d in got_status] == statuses
    # Recorded timing scaled by the rate: 0.98 s recorded -> 0.49 s.
    expected_span = (N_TIPS - 1) * SPACING_NS / 1e9 / rate
    # Wall-clock bounds. Never early (the schedule is a floor); late only by what a loaded
    # 2-core CI machine may take from the replay thread and from our executor (arrivals
    # can bunch), so the upper bounds are loose. The scheduling itself is checked exactly
    # with an injected clock in test_schedule_does_not_drift.
    assert expected_span - 0.02 <= report.duration_s <= expected_span + 2.0
    arrival = np.array([t for t, _ in got_tips])
    assert 0.5 * expected_span <= arrival[-1] - arrival[0] <= expected_span + 2.5
    assert report.max_lateness_s < 2.0


class _FakePublisher:
    def __init__(self, log, clock, topic):
        self._log, self._clock, self._topic = log, clock, topic

    def publish(self, data):
        self._log.append((self._clock(), self._topic, data))

    def get_subscription_count(self):
        return 1

    def wait_for_all_acked(self, timeout):
        # Stands in for a subscriber that takes 0.3 s to acknowledge (and says whether it
        # did within the timeout); the injected clock advances accordingly.
        budget_s = timeout.nanoseconds / 1e9
        self._log.append((self._clock(), self._topic, ("flush", budget_s)))
        return budget_s >= 0.3


class _FakeNode:
    """Just what Replayer needs: publishers and a context that stays ok."""

    class context:
        @staticmethod
        def ok():
            return True

    def __init__(self, clock):
        self.log: list = []
        self._clock = clock

    def create_publisher(self, cls, topic, qos):
        return _FakePublisher(self.log, self._clock, topic)


def test_schedule_does_not_drift(ros_msgs):
    from probe_cell.replay import Replayer

    data, _, _ = _recording(ros_msgs)
    now = [100.0]
    oversleep = 0.003  # every sleep overruns by 3 ms, as a loaded machine would

    def sleep(dt):
        now[0] += dt + oversleep

    def clock():
        return now[0]

    node = _FakeNode(clock)
    replayer = Replayer(node, data)
    report = replayer.play(rate=1.0, sleep=sleep, clock=clock)
    times = np.array([t for t, topic, _ in node.log if topic == "/tip_poses"])
    deadlines = times[0] + np.arange(N_TIPS) * SPACING_NS / 1e9
    lateness = times - deadlines
    # Deadlines are absolute: lateness stays within one oversleep, never 50 of them.
    assert np.all(lateness >= -1e-9)
    assert lateness.max() <= oversleep + 1e-9
    assert report.max_lateness_s <= oversleep + 1e-9

    node.log.clear()
    report = Replayer(node, data, topics=["/execution_status"]).play(
        rate=4.0, loop=True, max_passes=3, sleep=sleep, clock=clock
    )
    assert report.passes == 3 and report.published == 3 * N_STATUS
    assert {topic for _, topic, _ in node.log} == {"/execution_status"}


def test_flush_waits_on_every_publisher_and_reports_a_miss(ros_msgs):
    from probe_cell.replay import Replayer

    data, _, _ = _recording(ros_msgs)
    node = _FakeNode(time.monotonic)
    replayer = Replayer(node, data)
    assert replayer.flush(5.0)
    budgets = [entry[1] for _, _, entry in node.log if isinstance(entry, tuple)]
    assert len(budgets) == 2 and all(0 < b <= 5.0 for b in budgets)
    node.log.clear()
    # A zero budget cannot wait for the (0.3 s) acknowledgement: reported, not hidden.
    assert not replayer.flush(0.0)
    # After a shutdown (Ctrl-C) nothing is waited for.
    node.log.clear()
    node.context = type("Down", (), {"ok": staticmethod(lambda: False)})
    assert not replayer.flush(5.0) and node.log == []


def test_replay_cli_refuses_a_bad_flush_timeout(ros_msgs, tmp_path, capsys):
    from probe_cell.replay import main

    data, _, _ = _recording(ros_msgs)
    path = tmp_path / "run.mcap"
    path.write_bytes(data)
    for bad in ("-1", "nan", "inf"):
        with pytest.raises(SystemExit) as exc:
            main([str(path), "--flush-timeout", bad])
        assert exc.value.code == 2
        assert "--flush-timeout must be finite and >= 0" in capsys.readouterr().err


def test_replay_refuses_bad_input(ros_msgs):
    from probe_cell.replay import Replayer

    data, _, _ = _recording(ros_msgs)
    node = _FakeNode(time.monotonic)
    with pytest.raises(RecordingError, match="rate must be positive and finite, got 0"):
        Replayer(node, data).play(rate=0)
    with pytest.raises(RecordingError, match=r"no messages on \['/nothing'\]"):
        Replayer(node, data, topics=["/nothing"])


def test_replay_cli_in_a_separate_process(ros_context, ros_msgs, python_process, tmp_path):
    from probe_cell.recorder import recording_qos

    data, tips, _ = _recording(ros_msgs)
    path = tmp_path / "run.mcap"
    path.write_bytes(data)
    got = _collect(ros_context, "/tip_poses", ros_msgs["geometry"].PoseArray, recording_qos())
    child = python_process(
        [
            "-m",
            "probe_cell.replay",
            str(path),
            "--rate",
            "4",
            "--topics",
            "/tip_poses",
            "--wait-for-subscribers",
            "15",
        ]
    )
    ros_context.wait_for(
        # Keep waiting after a clean exit: the last messages may still be in our reader's
        # queue. Stop early only if the replayer failed.
        lambda: len(got) == N_TIPS or child.popen.poll() not in (None, 0),
        30.0,
        "the replayed tip poses",
    )
    assert child.popen.wait(timeout=15) == 0, child.output()
    assert [d for _, d in got] == tips
    assert f"published {N_TIPS} messages in 1 pass(es)" in child.output()


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_replay_cli_stops_cleanly_on_a_signal(ros_msgs, python_process, tmp_path, signum):
    # SIGTERM shuts the context down without a KeyboardInterrupt: the end-of-replay flush
    # then meets a dead context (it raised RCLError before it checked).
    data, _, _ = _recording(ros_msgs)
    path = tmp_path / "run.mcap"
    path.write_bytes(data)
    child = python_process(["-m", "probe_cell.replay", str(path), "--loop"])
    wait_for(
        lambda: (
            f"pass 1: {N_TIPS + N_STATUS}/{N_TIPS + N_STATUS}" in child.output()
            or not child.alive()
        ),
        30.0,
        message="the first pass",
    )
    child.popen.send_signal(signum)
    assert child.popen.wait(timeout=15) == 0, child.output()
    assert "Traceback" not in child.output()
