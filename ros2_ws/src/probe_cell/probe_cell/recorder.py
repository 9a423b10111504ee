"""MCAP recorder of the cell topics and the ``probe-recorder`` CLI.

The recorder subscribes with ``raw=True``: the CDR bytes the middleware delivers go into
the file untouched (no deserialise/serialise round trip). ``log_time`` is the receive time:
the middleware's (system clock), or the node's ROS time when it runs with
``use_sim_time:=true`` (as ``ros2 bag record --use-sim-time``), so that a run faster than
real time is recorded on its own time; ``publish_time`` is the header stamp when the type
starts with a ``std_msgs/Header`` (else the middleware's source timestamp).

rosbag2 compatibility: a topic's channel is written when its first message arrives, with
the QoS profiles its publishers offer (``offered_qos_profiles``, rosbag2's YAML, see
:mod:`probe_cell.rosbag2_qos`) and their ``topic_type_hash``; a topic that never got a
message gets its channel when the file is closed if it has publishers then (a topic
nobody published has none). The file also holds rosbag2's ``rosbag2`` metadata record
(``ROS_DISTRO``).

Subscriptions are volatile (compatible with publishers of either durability), except on
the cell's latched topics (the executive's events, transient local): there the recorder
subscribes transient local, so an event published before the executive had matched the
recorder is delivered when it does, and drops what was published before it started (an
earlier run's events, by their source timestamps).

Run metadata (``probe_cell.run``) is written when recording starts; every plan seen on a
``probe_msgs/msg/ManipulationPlan`` topic is also stored as a ``probe_cell.plan`` metadata
record and a ``plan/<plan_id>.json`` attachment, the moment it arrives (its ``plan_json``,
or the ``probe-plan/1`` document rebuilt from the message fields when it has none).
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import shutil
import signal
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO

import rclpy
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions

from probe_cell.errors import MessageDefinitionError, RecordingError
from probe_cell.mcap_io.layout import PLAN_METADATA, RUN_METADATA, STOP_METADATA
from probe_cell.mcap_io.writer import DEFAULT_CHUNK_SIZE, CdrMcapWriter, run_metadata
from probe_cell.recorder_health import RecorderHealth
from probe_cell.rosbag2_qos import (
    DURATION_INFINITE_NS,
    QosRecord,
    offered_qos_profiles_yaml,
    parse_offered_qos_profiles,
)
from probe_cell.schemas import header_stamp_ns, normalize_type_name, schema_name
from probe_common.errors import ProbeError
from probe_common.ros.dds import apply_dds_defaults
from probe_common.ros.diagnostics import DiagnosticsPublisher
from probe_common.ros.interfaces import (
    CLOCK_TOPIC,
    DIAGNOSTICS_TOPIC,
    DISTURBANCES_TOPIC,
    EXECUTE_TOPIC,
    EXECUTION_STATUS_TOPIC,
    EXECUTIVE_EVENTS_TOPIC,
    JOINT_STATES_TOPIC,
    LATCHED_TOPICS,
    OBJECT_POSE_MEASURED_TOPIC,
    OBJECT_POSE_TOPIC,
    SCENE_TOPIC,
    TIP_POSES_TOPIC,
    absolute,
    latched_qos,
    reliable_qos,
)
from probe_common.ros.node_runner import split_ros_args
from probe_planner.conversions import plan_document_from_msg

__all__ = [
    "CELL_TOPICS",
    "LIVE_TOPICS",
    "McapRecorder",
    "main",
    "message_class",
]

#: The cell's topics and their types (docs/recording.md); recorded by default.
CELL_TOPICS: dict[str, str] = {
    absolute(EXECUTE_TOPIC): "probe_msgs/msg/ManipulationPlan",
    absolute(TIP_POSES_TOPIC): "geometry_msgs/msg/PoseArray",
    absolute(JOINT_STATES_TOPIC): "sensor_msgs/msg/JointState",
    absolute(OBJECT_POSE_TOPIC): "geometry_msgs/msg/PoseStamped",
    absolute(EXECUTION_STATUS_TOPIC): "probe_msgs/msg/ExecutionStatus",
    absolute(SCENE_TOPIC): "visualization_msgs/msg/MarkerArray",
    CLOCK_TOPIC: "rosgraph_msgs/msg/Clock",
    DIAGNOSTICS_TOPIC: "diagnostic_msgs/msg/DiagnosticArray",
}

#: What the closed loop adds (``probe-cell --profile/--closed-loop`` and ``probe-recorder``
#: by default record these too): the camera's measured pose, the driver's disturbances
#: (JSON, docs/driver.md "Disturbance profiles") and the executive's events (JSON: goals,
#: replans, each goal's outcome and reason; docs/executive.md).
LIVE_TOPICS: dict[str, str] = {
    absolute(OBJECT_POSE_MEASURED_TOPIC): "geometry_msgs/msg/PoseWithCovarianceStamped",
    absolute(DISTURBANCES_TOPIC): "std_msgs/msg/String",
    absolute(EXECUTIVE_EVENTS_TOPIC): "std_msgs/msg/String",
}

PLAN_TYPE = "probe_msgs/msg/ManipulationPlan"


def message_class(type_name: str) -> type:
    """The rclpy message class of ``pkg/msg/Name`` (imported from ``pkg.msg``).

    Raises
    ------
    MessageDefinitionError
        If the package's Python bindings are not installed or lack the type.
    """
    package, name = normalize_type_name(type_name)
    try:
        module = importlib.import_module(f"{package}.msg")
        return getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise MessageDefinitionError(
            f"message type {package}/msg/{name} has no Python bindings ({exc}); is "
            f"{package} built and installed?"
        ) from exc


#: Subscription queue depth: 10 s of a 1 kHz topic. The DDS reader acknowledges a message
#: when it enters this queue; a keep-last queue that overflows while the executor is held
#: up (a flush, a GC pass, a loaded machine: CI saw a 1 000-deep queue overflow at 4 kHz)
#: drops acknowledged messages from the middle of the stream. The queue grows as it fills
#: (nothing is allocated up front), so the depth costs nothing while the recorder keeps up.
RECORDING_QOS_DEPTH = 10_000


def recording_qos(depth: int = RECORDING_QOS_DEPTH) -> QoSProfile:
    """Reliable, volatile, keep-last ``depth``: compatible with reliable publishers of
    either durability, and deep enough for kHz bursts while the executor is busy."""
    return reliable_qos(depth)


def is_latched(topic: str) -> bool:
    """True for a cell topic published transient local (its last name in
    :data:`~probe_common.ros.interfaces.LATCHED_TOPICS`, in any namespace)."""
    return topic.rsplit("/", 1)[-1] in LATCHED_TOPICS


def topic_recording_qos(
    topic: str, depth: int = RECORDING_QOS_DEPTH, offered: Sequence[QoSProfile] = ()
) -> QoSProfile:
    """The recorder's subscription profile for ``topic``: :func:`recording_qos`, transient
    local for a latched cell topic (:func:`is_latched`), so that what its publisher sent
    before the two matched is delivered once they do (the recorder keeps only what was
    published after it started). ``offered``: the profiles of the topic's publishers on
    the graph now; one of them volatile (e.g. the replay of a file recorded before the
    events were latched) keeps the subscription volatile, which every publisher matches."""
    volatile = any(p.durability == DurabilityPolicy.VOLATILE for p in offered)
    if is_latched(topic) and not volatile:
        return latched_qos(depth)
    return recording_qos(depth)


def _ns(duration) -> int:
    return int(duration.nanoseconds)


def qos_record_from_profile(profile: QoSProfile) -> QosRecord:
    """An rclpy ``QoSProfile`` (e.g. a publisher's, from the graph) → :class:`QosRecord`."""
    return QosRecord(
        history=profile.history.name.lower(),
        depth=int(profile.depth),
        reliability=profile.reliability.name.lower(),
        durability=profile.durability.name.lower(),
        deadline_ns=_ns(profile.deadline),
        lifespan_ns=_ns(profile.lifespan),
        liveliness=profile.liveliness.name.lower(),
        liveliness_lease_duration_ns=_ns(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def _duration(ns: int) -> Duration:
    return Duration(nanoseconds=min(int(ns), DURATION_INFINITE_NS))


def qos_profile_from_record(record: QosRecord, depth: int | None = None) -> QoSProfile:
    """A recorded :class:`QosRecord` → an rclpy ``QoSProfile`` to publish with.

    Parameters
    ----------
    record : QosRecord
    depth : int, optional
        Keep-last depth to use instead of the recorded history (a replay publishes in
        bursts; rosbag2 likewise replaces the history on playback).
    """
    history = HistoryPolicy[record.history.upper()]
    if depth is not None:
        history = HistoryPolicy.KEEP_LAST
    return QoSProfile(
        history=history,
        depth=int(depth if depth is not None else max(record.depth, 1)),
        reliability=ReliabilityPolicy[record.reliability.upper()],
        durability=DurabilityPolicy[record.durability.upper()],
        deadline=_duration(record.deadline_ns),
        lifespan=_duration(record.lifespan_ns),
        liveliness=LivelinessPolicy[record.liveliness.upper()],
        liveliness_lease_duration=_duration(record.liveliness_lease_duration_ns),
        avoid_ros_namespace_conventions=record.avoid_ros_namespace_conventions,
    )


def replay_qos(offered_qos_profiles: str, depth: int) -> QoSProfile:
    """The QoS to replay a channel with, from its recorded ``offered_qos_profiles``.

    As ``ros2 bag play``: when every recorded publisher offered the same policies that
    decide compatibility (reliability, durability, deadline, liveliness), those, with a
    keep-last ``depth`` history; else (mixed publishers, or nothing recorded) the
    recorder's own profile (:func:`recording_qos`), reliable and volatile.
    """
    records = parse_offered_qos_profiles(offered_qos_profiles)
    if not records:
        return recording_qos(depth)
    first = records[0]
    key = (
        first.reliability,
        first.durability,
        first.deadline_ns,
        first.liveliness,
        first.liveliness_lease_duration_ns,
    )
    for r in records[1:]:
        if key != (
            r.reliability,
            r.durability,
            r.deadline_ns,
            r.liveliness,
            r.liveliness_lease_duration_ns,
        ):
            return recording_qos(depth)
    return qos_profile_from_record(first, depth)


def type_hash_text(type_hash) -> str:
    """rclpy's ``TypeHash`` → rosbag2's ``topic_type_hash`` string (``RIHS01_<hex>``); ""
    when the middleware gave none."""
    value = bytes(getattr(type_hash, "value", b"") or b"")
    version = int(getattr(type_hash, "version", 0) or 0)
    if not version or not any(value):
        return ""
    return f"RIHS{version:02d}_{value.hex()}"


class McapRecorder:
    """Records topics of ``node`` to an MCAP stream.

    A context manager over a binary stream: ``__exit__`` calls :meth:`close`, which writes
    the summary and footer. The stream is left open (the caller owns it).

    Parameters
    ----------
    node : rclpy.node.Node
        Node that owns the subscriptions; the caller spins it (any executor).
    output : IO[bytes]
        Writable binary stream (file opened ``"wb"`` or :class:`io.BytesIO`).
    topics : mapping of str to (str or None), or sequence of str
        Topics to record. A mapping gives types explicitly (``None``: resolve from the
        graph); in a sequence, cell topics take their :data:`CELL_TOPICS` type and others
        are resolved from the graph as soon as a publisher appears.
    run_metadata : mapping of str to str, optional
        Extra ``probe_cell.run`` entries (``object``, ``parameters``, ``plan`` ...).
    chunk_size : int
        Chunk size [bytes] (see :class:`~probe_cell.mcap_io.CdrMcapWriter`).
    flush_interval_s : float
        Longest time an open chunk stays in memory [s]: bounds what a SIGKILL loses.
    compression : {"auto", "zstd", "lz4", "none"}
    qos_depth : int
        Subscription queue depth.
    discovery_period_s : float
        Period [s] of the graph look-up for topics whose type is not yet known.
    diagnostics : bool
        Publish the recorder's health on ``/diagnostics`` (docs/recording.md, "Health").
    """

    def __init__(
        self,
        node: Node,
        output: IO[bytes],
        topics: Mapping[str, str | None] | Sequence[str] = CELL_TOPICS,
        *,
        run_metadata: Mapping[str, str] | None = None,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        flush_interval_s: float = 0.5,
        compression: str = "auto",
        qos_depth: int = RECORDING_QOS_DEPTH,
        discovery_period_s: float = 0.5,
        diagnostics: bool = True,
    ) -> None:
        if isinstance(topics, Mapping):
            wanted = {str(t): (schema_name(ty) if ty else None) for t, ty in topics.items()}
        else:
            wanted = {str(t): CELL_TOPICS.get(str(t)) for t in topics}
        if not wanted:
            raise RecordingError("no topics to record")
        for topic in wanted:
            if not topic.startswith("/"):
                raise RecordingError(f"topic names must be absolute, got {topic!r}")
        self._node = node
        self._output = output
        self._lock = threading.Lock()
        self.health = RecorderHealth(qos_depth)
        self._writer = CdrMcapWriter(
            output,
            chunk_size=chunk_size,
            flush_interval_s=flush_interval_s,
            compression=compression,
        )
        self._qos_depth = qos_depth  # of every subscription (topic_recording_qos)
        self._latched: set[str] = set()  # subscribed transient local (topic_recording_qos)
        self._group = MutuallyExclusiveCallbackGroup()
        self._subscriptions: dict[str, object] = {}
        self._pending: dict[str, str | None] = {}
        self._plans_seen: set[str] = set()
        self._closed = False
        self._latest_publish_ns: dict[str, int] = {}
        self._declared: dict[str, str] = {}  # subscribed topic -> type (channel comes later)
        self._last_log_ns = 0
        self._start_ns = time.time_ns()
        #: True when log times are the node's ROS time (use_sim_time): "sim" in the file.
        self.sim_time = bool(node.get_parameter("use_sim_time").value)
        meta = dict(run_metadata or {})
        meta.setdefault("clock", "sim" if self.sim_time else "system")
        record = _run_record(list(wanted), meta, self._start_ns)
        self._writer.add_metadata(RUN_METADATA, record)
        for topic, type_name in wanted.items():
            if type_name is None:
                self._pending[topic] = None
            else:
                self._subscribe(topic, type_name)
        # One timer both flushes stale chunks (low-rate topics) and discovers pending types.
        self._timer = node.create_timer(
            min(flush_interval_s / 2, discovery_period_s), self._on_timer, self._group
        )
        self._diagnostics = DiagnosticsPublisher(node, self._health) if diagnostics else None

    # -- context manager --------------------------------------------------------------------
    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    # -- state --------------------------------------------------------------------------------
    @property
    def message_counts(self) -> dict[str, int]:
        """Messages recorded per subscribed topic (0 for those without a message yet)."""
        with self._lock:
            return self._counts_locked()

    def _counts_locked(self) -> dict[str, int]:
        written = self._writer.message_counts
        return {topic: written.get(topic, 0) for topic in self._declared}

    def latest_publish_ns(self, topic: str) -> int | None:
        """Largest publish time recorded on ``topic`` [ns], or None before its first message.

        The publish time is the message's ``header.stamp`` for types that start with a
        header, else the DDS source timestamp (wall clock at ``publish``). Messages of one
        topic arrive in order, so once this reaches a message's publish time, that message
        is in the file: what ``probe-cell`` waits for before closing.
        """
        with self._lock:
            return self._latest_publish_ns.get(topic)

    @property
    def topic_types(self) -> dict[str, str]:
        """``{topic: "pkg/msg/Name"}`` of the topics subscribed so far."""
        with self._lock:
            return dict(self._declared)

    @property
    def pending_topics(self) -> list[str]:
        """Topics whose type has not been seen on the graph yet (not recorded yet)."""
        return sorted(self._pending)

    def record_plan_metadata(self, plan_json: str, *, plan_id: str = "", **extra: str) -> None:
        """Store a plan (``probe-plan/1`` JSON) as metadata and attachment now."""
        with self._lock:
            self._store_plan(plan_json, plan_id, extra)

    def _health(self):
        """The ``/diagnostics`` status: queues, drops, file size, free disk."""
        for topic, intake in list(self.health.topics.items()):
            try:
                intake.single_publisher = self._node.count_publishers(topic) == 1
            except Exception:  # the graph may be gone at shutdown
                intake.single_publisher = False
        try:
            file_bytes = self._output.tell()
        except (OSError, ValueError):
            file_bytes = None
        name = getattr(self._output, "name", None)
        free = None
        if isinstance(name, str):
            try:
                free = shutil.disk_usage(os.path.dirname(os.path.abspath(name))).free
            except OSError:
                free = None
        with self._lock:
            messages = sum(self._writer.message_counts.values())
            status = self.health.status(
                f"{self._node.get_name()}: recorder",
                "MCAP recorder",
                file_bytes=file_bytes,
                disk_free_bytes=free,
                messages=messages,
            )
        return [status]

    # -- subscriptions --------------------------------------------------------------------------
    def _subscribe(self, topic: str, type_name: str) -> None:
        cls = message_class(type_name)
        with self._lock:
            # Checks the definition now (an error names the type); the channel itself is
            # written with the first message, when the publishers' QoS is known.
            self._writer.check_type(type_name)
            self._declared[topic] = schema_name(type_name)
        is_plan = schema_name(type_name) == PLAN_TYPE

        def on_message(data: bytes, info: dict) -> None:
            self._on_message(topic, cls if is_plan else None, data, info)

        offered = [i.qos_profile for i in self._publishers_info(topic)]
        qos = topic_recording_qos(topic, self._qos_depth, offered)
        if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL:
            self._latched.add(topic)
        self._subscriptions[topic] = self._node.create_subscription(
            cls, topic, on_message, qos, callback_group=self._group, raw=True
        )
        self._node.get_logger().info(f"recording {topic} [{schema_name(type_name)}]")

    def _publishers_info(self, topic: str) -> list:
        try:
            return list(self._node.get_publishers_info_by_topic(topic))
        except Exception:  # the graph may be gone at shutdown; record what is known
            return []

    def _channel_metadata(self, topic: str) -> dict[str, str]:
        """rosbag2's channel metadata: the publishers' offered QoS and type hash."""
        infos = self._publishers_info(topic)
        hashes = {type_hash_text(getattr(i, "topic_type_hash", None)) for i in infos}
        return {
            "offered_qos_profiles": offered_qos_profiles_yaml(
                [qos_record_from_profile(i.qos_profile) for i in infos]
            ),
            "topic_type_hash": next(iter(hashes)) if len(hashes) == 1 else "",
        }

    def _has_publishers(self, topic: str) -> bool:
        return bool(self._publishers_info(topic))

    def _ensure_channel(self, topic: str) -> None:
        if not self._writer.has_channel(topic):
            self._writer.add_channel(
                topic, self._declared[topic], metadata=self._channel_metadata(topic)
            )

    def _log_time_ns(self, received: int, publish: int | None) -> int:
        """The time to log: the middleware's receive time; with use_sim_time, the message's
        header stamp (its sim time) when it has one, else the node's ROS time at reception
        (before the first ``/clock``, the last logged time). In sim time the stamp, not the
        reception: rclpy keeps only the latest ``/clock``, so a recorder whose executor
        is behind would log a backlog at a later sim time and shift the run's timeline."""
        if not self.sim_time:
            return received
        if publish is not None:
            return publish
        now = self._node.get_clock().now().nanoseconds
        return now if now > 0 else (self._last_log_ns or received)

    def _on_message(self, topic: str, plan_cls, data: bytes, info: dict) -> None:
        taken = time.time_ns()
        received = info.get("received_timestamp") or taken
        source = info.get("source_timestamp") or received
        if topic in self._latched and source < self._start_ns:
            return  # a latched topic's history from before this recording started
        with self._lock:
            if self._closed:
                return
            self.health.intake(topic).on_message(
                received, taken, info.get("publication_sequence_number") or 0
            )
            self._ensure_channel(topic)
            stamp = header_stamp_ns(data) if self._writer.has_header(topic) else None
            publish = stamp if stamp is not None else source
            log_time = self._log_time_ns(received, stamp)
            self._last_log_ns = max(self._last_log_ns, log_time)
            self._writer.write(
                topic,
                data,
                log_time_ns=log_time,
                publish_time_ns=publish,
                sequence=info.get("publication_sequence_number") or 0,
            )
            if publish > self._latest_publish_ns.get(topic, -1):
                self._latest_publish_ns[topic] = publish
            if plan_cls is not None:
                try:
                    plan = deserialize_message(data, plan_cls)
                    # Plans travel without their JSON copy unless asked: rebuild it.
                    plan_json = plan.plan_json or json.dumps(plan_document_from_msg(plan))
                except Exception as exc:  # a malformed plan is still recorded, just not indexed
                    self._node.get_logger().warning(f"cannot decode plan on {topic}: {exc}")
                    return
                self._store_plan(
                    plan_json,
                    plan.plan_id,
                    {
                        "object": plan.object_name,
                        "mesh_uri": plan.mesh_uri,
                        "mesh_sha256": plan.mesh_sha256,
                        "plan_json_from": "message" if plan.plan_json else "fields",
                        "topic": topic,
                    },
                )

    def _store_plan(self, plan_json: str, plan_id: str, extra: Mapping[str, str]) -> None:
        if not plan_json:
            return
        key = plan_id or f"plan-{len(self._plans_seen) + 1}"
        if key in self._plans_seen:
            return  # the same plan re-sent (e.g. latched): stored once
        self._plans_seen.add(key)
        record = {"plan_id": key, "plan_json": plan_json, **{k: str(v) for k, v in extra.items()}}
        self._writer.add_metadata(PLAN_METADATA, record)
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in key)
        self._writer.add_attachment(f"plan/{safe}.json", "application/json", plan_json.encode())

    def _on_timer(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._writer.maybe_flush()
        if self._pending:
            self._discover()

    def _discover(self) -> None:
        graph = dict(self._node.get_topic_names_and_types())
        for topic in list(self._pending):
            types = graph.get(topic)
            if not types:
                continue
            if len(types) > 1:
                self._node.get_logger().warning(
                    f"{topic} has several types {types}; recording {types[0]}"
                )
            try:
                self._subscribe(topic, types[0])
            except (MessageDefinitionError, RecordingError) as exc:
                self._node.get_logger().error(f"cannot record {topic}: {exc}")
            del self._pending[topic]

    # -- shutdown -----------------------------------------------------------------------------
    def close(self) -> dict[str, int]:
        """Stop recording, write the summary and footer; returns the message counts.

        Idempotent. Safe after the context was shut down (SIGINT/SIGTERM): the file is
        finished first, the ROS entities destroyed after.
        """
        with self._lock:
            if self._closed:
                return self._counts_locked()
            self._closed = True
            # A topic without a message still gets its channel if it has publishers (as
            # rosbag2 records every topic it discovered); one nobody published is left out
            # (it is in probe_cell.run's topics and probe_cell.stop's counts).
            for topic in self._declared:
                if not self._writer.has_channel(topic) and self._has_publishers(topic):
                    self._ensure_channel(topic)
            counts = self._counts_locked()
            self._writer.add_metadata(
                STOP_METADATA,
                {
                    "stop_time_ns": str(time.time_ns()),
                    "message_counts": json.dumps(counts, sort_keys=True),
                    "pending_topics": json.dumps(sorted(self._pending)),
                },
            )
            self._writer.finish()
        try:
            if self._diagnostics is not None:
                self._diagnostics.destroy()
            self._node.destroy_timer(self._timer)
            for subscription in self._subscriptions.values():
                self._node.destroy_subscription(subscription)
        except Exception:  # the context may already be gone; the file is what matters
            pass
        return counts


def _run_record(topics: list[str], meta: dict[str, str], start_ns: int) -> dict[str, str]:
    parameters = meta.pop("parameters", None)
    try:
        params = json.loads(parameters) if parameters else {}
    except json.JSONDecodeError:
        params = {"value": parameters}
    return run_metadata(
        topics=topics,
        object_name=meta.pop("object", ""),
        parameters=params if isinstance(params, dict) else {"value": params},
        plan_json=meta.pop("plan", ""),
        extra=meta,
        start_time_ns=start_ns,
    )


# -- command line ---------------------------------------------------------------------------


def _parse_topics(items: Sequence[str] | None) -> dict[str, str | None]:
    """``/a`` or ``/a:pkg/msg/Type`` items to a topic → type mapping."""
    if not items:  # the cell's topics and the closed loop's (channels only where published)
        return {**CELL_TOPICS, **LIVE_TOPICS}
    topics: dict[str, str | None] = {}
    for item in items:
        topic, _, type_name = item.partition(":")
        topics[topic] = type_name or CELL_TOPICS.get(topic) or LIVE_TOPICS.get(topic)
    return topics


def _parse_metadata(items: Sequence[str] | None) -> dict[str, str]:
    meta: dict[str, str] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SystemExit(f"probe-recorder: --metadata wants key=value, got {item!r}")
        if value.startswith("@"):
            # key=@file reads the value from a file (a plan JSON, a parameter YAML...).
            value = Path(value[1:]).read_text(encoding="utf-8")
        meta[key] = value
    return meta


def drain(executor, recorder: McapRecorder, *, quiet_s: float = 0.05, budget_s: float = 2.0) -> int:
    """Record what the middleware already holds before the file is closed.

    A stop request (SIGTERM, SIGINT, ``--duration``) can land while messages the DDS
    reader has already received and acknowledged wait in the subscription queues; closing
    at once would drop them (at 4 kHz up to a queue depth per topic). So spin until no
    message came in for ``quiet_s`` seconds, at most ``budget_s`` seconds.

    Returns
    -------
    int
        Messages recorded while draining.
    """
    start = last = sum(recorder.message_counts.values())
    now = time.monotonic()
    deadline, quiet_since = now + budget_s, now
    while now < deadline and now - quiet_since < quiet_s:
        executor.spin_once(timeout_sec=0.01)
        now = time.monotonic()
        total = sum(recorder.message_counts.values())
        if total != last:
            last, quiet_since = total, now
    return last - start


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="probe-recorder",
        description=(
            "Record cell topics to MCAP (ros2msg schemas, raw CDR). SIGINT/SIGTERM close the "
            "file cleanly. Repair a file left by a killed recorder with "
            "'probe-mcap-recover BROKEN.mcap FIXED.mcap'."
        ),
    )
    parser.add_argument("--output", "-o", required=True, help="MCAP file to write")
    parser.add_argument(
        "--topics",
        nargs="+",
        metavar="TOPIC[:TYPE]",
        help=f"topics to record (default: {' '.join({**CELL_TOPICS, **LIVE_TOPICS})}); "
        "unknown types are taken from the ROS graph",
    )
    parser.add_argument(
        "--metadata",
        nargs="+",
        metavar="KEY=VALUE",
        help="run metadata (object=..., parameters=JSON, plan=@plan.json, any key)",
    )
    parser.add_argument("--duration", type=float, help="stop after this many seconds")
    parser.add_argument("--chunk-size", type=int, default=DEFAULT_CHUNK_SIZE, help="[bytes]")
    parser.add_argument(
        "--flush-interval",
        type=float,
        default=0.5,
        help="longest time a chunk stays in memory [s] (bounds what SIGKILL loses)",
    )
    parser.add_argument("--compression", default="auto", choices=["auto", "zstd", "lz4", "none"])
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """``probe-recorder``: record until SIGINT/SIGTERM (or ``--duration``)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    argv, ros_args = split_ros_args(argv)
    args = _build_parser().parse_args(argv)
    topics = _parse_topics(args.topics)
    meta = _parse_metadata(args.metadata)

    # Our own SIGINT/SIGTERM handlers: rclpy's would shut the context down under a spinning
    # executor (an RCLError race); a flag lets the loop end and the file be finished.
    apply_dds_defaults()  # discovery stays on this host unless configured
    rclpy.init(args=["probe-recorder", *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    previous = {
        sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)
    }
    node = rclpy.create_node("probe_recorder")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    counts: dict[str, int] = {}
    try:
        with open(args.output, "wb") as stream:
            try:
                recorder = McapRecorder(
                    node,
                    stream,
                    topics,
                    run_metadata=meta,
                    chunk_size=args.chunk_size,
                    flush_interval_s=args.flush_interval,
                    compression=args.compression,
                )
            except ProbeError as exc:
                print(f"probe-recorder: {exc}", file=sys.stderr)
                stream.close()
                Path(args.output).unlink(missing_ok=True)  # a header-only file helps nobody
                return 2
            # Line-buffered readiness line: process supervisors and tests wait for it.
            print(f"probe-recorder: recording {', '.join(topics)} to {args.output}", flush=True)
            deadline = math.inf if args.duration is None else time.monotonic() + args.duration
            try:
                while not stop.is_set() and time.monotonic() < deadline:
                    executor.spin_once(timeout_sec=0.1)
                drain(executor, recorder)
            except (KeyboardInterrupt, ExternalShutdownException):
                pass
            finally:
                counts = recorder.close()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    total = sum(counts.values())
    detail = ", ".join(f"{t} {n}" for t, n in counts.items())
    print(f"probe-recorder: wrote {total} messages to {args.output} ({detail})", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
