"""Replay of an MCAP recording: re-publish the stored CDR with the original timing.

Message ``i`` is published at ``t0 + (log_time_i - log_time_0) / rate`` on the monotonic
clock. Each deadline is computed from the start, not from the previous message, so
scheduling jitter does not accumulate over a long recording. The bytes are published as
recorded (rclpy publishes ``bytes`` as an already serialised message); publisher types
come from the schema names, publisher QoS from the channels' ``offered_qos_profiles`` (the
recorded publishers' reliability, durability, deadline and liveliness, as ``ros2 bag play``
offers them; :func:`probe_cell.recorder.replay_qos`).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from probe_cell.errors import RecordingError
from probe_cell.mcap_io.layout import Source
from probe_cell.mcap_io.reader import RecordedMessage, iter_raw_messages, read_channel_metadata
from probe_cell.recorder import message_class, replay_qos
from probe_common.ros.dds import apply_dds_defaults
from probe_common.ros.node_runner import split_ros_args

__all__ = ["ReplayReport", "Replayer", "main"]


@dataclass(frozen=True)
class ReplayReport:
    """Outcome of :meth:`Replayer.play`.

    Attributes
    ----------
    published : int
        Messages published (all passes).
    passes : int
        Complete passes over the recording.
    duration_s : float
        Wall time of the replay [s].
    max_lateness_s : float
        Largest delay of a publish after its deadline [s].
    """

    published: int
    passes: int
    duration_s: float
    max_lateness_s: float


class Replayer:
    """Publishes a recording's messages on ``node`` with their recorded timing.

    Parameters
    ----------
    node : rclpy.node.Node
        Node owning the publishers. It need not be spun: publishing needs no executor.
    source : path, bytes or IO[bytes]
        A complete MCAP recording (repair a truncated one with ``probe-mcap-recover``).
    topics : sequence of str, optional
        Only these topics; default all recorded topics.
    qos_depth : int
        Publisher queue depth (keep-last; the other policies are the recorded ones).

    Raises
    ------
    RecordingError
        If the recording is empty (after topic selection), has a schema-less channel, or
        a channel whose ``offered_qos_profiles`` cannot be read.
    """

    def __init__(
        self,
        node: Node,
        source: Source,
        *,
        topics: Sequence[str] | None = None,
        qos_depth: int = 1000,
    ) -> None:
        self._node = node
        self._messages: list[RecordedMessage] = list(iter_raw_messages(source, topics))
        if not self._messages:
            which = f" on {list(topics)}" if topics else ""
            raise RecordingError(f"the recording has no messages{which}")
        types: dict[str, str] = {}
        for message in self._messages:
            if not message.schema_name:
                raise RecordingError(f"topic {message.topic!r} has no schema; cannot replay it")
            types.setdefault(message.topic, message.schema_name)
        channels = read_channel_metadata(source)
        #: The QoS each topic is published with (from the recording).
        self.topic_qos = {
            topic: replay_qos(channels.get(topic, {}).get("offered_qos_profiles", ""), qos_depth)
            for topic in types
        }
        self._publishers = {
            topic: node.create_publisher(message_class(type_name), topic, self.topic_qos[topic])
            for topic, type_name in types.items()
        }
        self.topic_types = types

    @property
    def message_count(self) -> int:
        """Messages in one pass."""
        return len(self._messages)

    @property
    def duration_s(self) -> float:
        """Recorded span [s] from the first to the last message."""
        return (self._messages[-1].log_time_ns - self._messages[0].log_time_ns) / 1e9

    def wait_for_subscribers(self, timeout_s: float, *, count: int = 1) -> bool:
        """Wait until every publisher has ``count`` matched subscriptions (discovery done).

        Returns
        -------
        bool
            True if all matched before ``timeout_s`` [s].
        """
        deadline = time.monotonic() + timeout_s
        while True:
            if all(p.get_subscription_count() >= count for p in self._publishers.values()):
                return True
            if time.monotonic() >= deadline or not self._node.context.ok():
                return False
            time.sleep(0.02)

    def flush(self, timeout_s: float = 5.0) -> bool:
        """Wait until every reliable subscriber has acknowledged what was published.

        Publishing only queues a message; a process that exits right after the last
        ``publish`` can take the tail of the recording with it. Call this before shutting
        down.

        Parameters
        ----------
        timeout_s : float
            Total time to wait [s], shared by all publishers.

        Returns
        -------
        bool
            True if every publisher's data was acknowledged in time; False also when the
            context has shut down (then nothing is waited for).
        """
        deadline = time.monotonic() + timeout_s
        acked = True
        for publisher in self._publishers.values():
            if not self._node.context.ok():
                return False  # shut down (Ctrl-C): nothing more will be delivered
            remaining = max(0.0, deadline - time.monotonic())
            try:
                acked &= publisher.wait_for_all_acked(Duration(nanoseconds=int(remaining * 1e9)))
            except RuntimeError:  # rclpy's RCLError: the context shut down while we waited
                return False
        return acked

    def play(
        self,
        *,
        rate: float = 1.0,
        loop: bool = False,
        max_passes: int | None = None,
        progress: Callable[[int, int, int], None] | None = None,
        sleep: Callable[[float], None] = time.sleep,
        clock: Callable[[], float] = time.monotonic,
    ) -> ReplayReport:
        """Publish the recording, blocking until done (or the context shuts down).

        Parameters
        ----------
        rate : float
            Speed factor (2.0 = twice as fast). Must be positive and finite.
        loop : bool
            Start over after the last message, until the context shuts down (or
            ``max_passes``).
        max_passes : int, optional
            Stop after this many passes (default 1, or unbounded with ``loop``).
        progress : callable, optional
            Called as ``progress(index, count, pass_index)`` at most about once a second.
        sleep, clock : callable
            Injected for tests; default :func:`time.sleep`, :func:`time.monotonic`.

        Returns
        -------
        ReplayReport
        """
        if not (rate > 0 and rate < float("inf")):
            raise RecordingError(f"rate must be positive and finite, got {rate!r}")
        passes_wanted = max_passes if max_passes is not None else (None if loop else 1)
        first_ns = self._messages[0].log_time_ns
        offsets_s = [(m.log_time_ns - first_ns) / 1e9 / rate for m in self._messages]
        publishers = [self._publishers[m.topic] for m in self._messages]
        published = 0
        passes = 0
        lateness = 0.0
        start = clock()
        last_report = start
        context = self._node.context

        def wait_until(deadline: float) -> bool:
            """Sleep until ``deadline``; False if the context shut down meanwhile."""
            while (remaining := deadline - clock()) > 0:
                # Sleep in slices so that a shutdown (Ctrl-C) is noticed promptly.
                sleep(min(remaining, 0.1))
                if not context.ok():
                    return False
            return context.ok()

        while context.ok() and (passes_wanted is None or passes < passes_wanted):
            t0 = clock()
            for i, offset in enumerate(offsets_s):
                deadline = t0 + offset
                if not wait_until(deadline):
                    break
                lateness = max(lateness, clock() - deadline)
                publishers[i].publish(self._messages[i].data)
                published += 1
                if progress is not None and clock() - last_report >= 1.0:
                    progress(i + 1, len(offsets_s), passes)
                    last_report = clock()
            else:
                passes += 1
                if progress is not None:
                    progress(len(offsets_s), len(offsets_s), passes - 1)
                continue
            break  # the context shut down mid-pass
        return ReplayReport(
            published=published,
            passes=passes,
            duration_s=clock() - start,
            max_lateness_s=lateness,
        )


def main(argv: Sequence[str] | None = None) -> int:
    """``probe-replay FILE.mcap [--rate R] [--loop] [--topics ...]``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    argv, ros_args = split_ros_args(argv)
    parser = argparse.ArgumentParser(
        prog="probe-replay",
        description="Re-publish an MCAP recording with its original timing.",
    )
    parser.add_argument("recording", help="MCAP file (written by probe-recorder or rosbag2)")
    parser.add_argument("--rate", type=float, default=1.0, help="speed factor (default 1.0)")
    parser.add_argument("--loop", action="store_true", help="start over at the end")
    parser.add_argument("--topics", nargs="+", help="only these topics")
    parser.add_argument(
        "--wait-for-subscribers",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="wait up to this long for a subscriber on every topic before starting",
    )
    parser.add_argument(
        "--flush-timeout",
        type=float,
        default=5.0,
        metavar="SECONDS",
        help="at the end, wait up to this long for subscribers to acknowledge (default 5)",
    )
    args = parser.parse_args(argv)
    if not 0.0 <= args.flush_timeout < float("inf"):
        parser.error(f"--flush-timeout must be finite and >= 0, got {args.flush_timeout!r}")

    apply_dds_defaults()  # discovery stays on this host unless configured
    rclpy.init(args=["probe-replay", *ros_args])
    node = rclpy.create_node("probe_replay")
    status = 0
    try:
        replayer = Replayer(node, args.recording, topics=args.topics)
        print(
            f"probe-replay: {replayer.message_count} messages over {replayer.duration_s:.2f} s "
            f"on {', '.join(replayer.topic_types)} (rate {args.rate:g}"
            f"{', loop' if args.loop else ''})",
            flush=True,
        )
        if args.wait_for_subscribers > 0 and not replayer.wait_for_subscribers(
            args.wait_for_subscribers
        ):
            print("probe-replay: not every topic has a subscriber; starting anyway", flush=True)

        def progress(index: int, count: int, pass_index: int) -> None:
            print(f"probe-replay: pass {pass_index + 1}: {index}/{count}", flush=True)

        report = replayer.play(rate=args.rate, loop=args.loop, progress=progress)
        print(
            f"probe-replay: published {report.published} messages in {report.passes} "
            f"pass(es), {report.duration_s:.2f} s, max lateness "
            f"{report.max_lateness_s * 1e3:.1f} ms",
            flush=True,
        )
        if node.context.ok() and not replayer.flush(args.flush_timeout):
            print(
                f"probe-replay: not every subscriber acknowledged the last messages within "
                f"{args.flush_timeout:g} s",
                flush=True,
            )
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RecordingError as exc:
        print(f"probe-replay: {exc}", file=sys.stderr)
        status = 2
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == "__main__":
    sys.exit(main())
