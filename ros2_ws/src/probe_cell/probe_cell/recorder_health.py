"""The recorder's health for ``/diagnostics`` (no ROS; docs/recording.md, "Health").

What a recorder can lose, measured from what it receives (per topic, the receive times and
publication sequence numbers the middleware hands over with each message):

- **queue depth**: how many messages of a topic waited in the subscription queue when a
  message arrived: the earlier messages still untaken at its receive time (exact, from
  the take times of the earlier ones: messages of one topic arrive in order);
- **dropped**: gaps in a publisher's sequence numbers (a keep-last queue that overflowed
  drops the oldest messages, which never reach the recorder); counted only on topics with
  one publisher (with several, the numbers interleave);
- the file size and the free disk space where the file is.

Levels: ERROR when messages were dropped since the last report, the deepest queue reached
:data:`QUEUE_FILL` ``[1]`` of its depth ("full"), or the disk has less than
:data:`DISK_FREE_BYTES` ``[1]`` free; WARN at ``[0]`` of either; else OK.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from probe_common.health import HealthStatus, Level

__all__ = ["DISK_FREE_BYTES", "QUEUE_FILL", "RecorderHealth", "TopicIntake"]

#: Queue fill thresholds (WARN, ERROR), shares of the subscription depth.
QUEUE_FILL = (0.5, 0.9)
#: Free disk thresholds (WARN, ERROR) [bytes].
DISK_FREE_BYTES = (1 << 30, 100 << 20)


@dataclass
class TopicIntake:
    """Receive-side bookkeeping of one topic (one writer: the topic's callback)."""

    #: Take times [ns] of the messages whose queue wait could still overlap a later one's.
    takes: deque = field(default_factory=deque)
    last_sequence: int = 0
    dropped: int = 0
    max_depth: int = 0
    single_publisher: bool = False

    def on_message(self, received_ns: int, taken_ns: int, sequence: int) -> int:
        """Account one message; returns the queue depth it met on arrival."""
        takes = self.takes
        while takes and takes[0] <= received_ns:
            takes.popleft()
        depth = len(takes)
        takes.append(taken_ns)
        self.max_depth = max(self.max_depth, depth)
        if sequence > 0:
            gap = sequence - self.last_sequence - 1
            if self.single_publisher and self.last_sequence > 0 and gap > 0:
                self.dropped += gap
            self.last_sequence = sequence
        return depth


@dataclass
class RecorderHealth:
    """The recorder's figures over its topics.

    Parameters
    ----------
    queue_capacity : int
        Depth of each subscription queue (the recording QoS).
    """

    queue_capacity: int
    topics: dict[str, TopicIntake] = field(default_factory=dict)
    _reported_dropped: int = 0

    def intake(self, topic: str) -> TopicIntake:
        """The bookkeeping of ``topic`` (created on first use)."""
        return self.topics.setdefault(topic, TopicIntake())

    def status(
        self,
        name: str,
        hardware_id: str,
        *,
        file_bytes: int | None,
        disk_free_bytes: int | None,
        messages: int,
    ) -> HealthStatus:
        """The status since the last call (the deepest queue is reset, drops are totals)."""
        deepest_topic, deepest = "", 0
        for topic, intake in self.topics.items():
            if intake.max_depth > deepest:
                deepest_topic, deepest = topic, intake.max_depth
            intake.max_depth = 0
        dropped = sum(t.dropped for t in self.topics.values())
        new_drops = dropped - self._reported_dropped
        self._reported_dropped = dropped
        fill = deepest / self.queue_capacity
        values = {
            "queue_depth": deepest,
            "queue_depth_topic": deepest_topic,
            "queue_capacity": self.queue_capacity,
            "dropped_messages": dropped,
            "messages": messages,
            "file_bytes": "" if file_bytes is None else file_bytes,
            "disk_free_bytes": "" if disk_free_bytes is None else disk_free_bytes,
        }
        problems, level = [], Level.OK
        if new_drops > 0:
            level = Level.ERROR
            problems.append(f"{new_drops} message(s) dropped")
        if fill >= QUEUE_FILL[1]:
            level = Level.ERROR
            problems.append(f"queue full: {deepest} of {self.queue_capacity} on {deepest_topic}")
        elif fill >= QUEUE_FILL[0]:
            level = max(level, Level.WARN)
            problems.append(f"queue {deepest} of {self.queue_capacity} on {deepest_topic}")
        if disk_free_bytes is not None:
            if disk_free_bytes < DISK_FREE_BYTES[1]:
                level = Level.ERROR
                problems.append(f"disk almost full: {disk_free_bytes >> 20} MiB free")
            elif disk_free_bytes < DISK_FREE_BYTES[0]:
                level = max(level, Level.WARN)
                problems.append(f"disk low: {disk_free_bytes >> 20} MiB free")
        if problems:
            return HealthStatus.of(name, hardware_id, level, "; ".join(problems), values)
        size = "" if file_bytes is None else f", {file_bytes / 1e6:.1f} MB"
        return HealthStatus.of(
            name, hardware_id, Level.OK, f"recording {messages} messages{size}", values
        )
