"""Writing MCAP files of CDR messages with ``ros2msg`` schemas (:class:`CdrMcapWriter`).

Pure Python: mcap and mcap_ros2 only, never rclpy. The ROS side (:mod:`probe_cell.recorder`)
hands this module the raw CDR bytes it receives, so nothing is re-serialised. The layout
the files follow is :mod:`probe_cell.mcap_io.layout`.

Crash safety: messages are grouped in small chunks (``chunk_size``, and at most
``flush_interval_s`` of data), each written and flushed to the OS as soon as it closes, so
a killed process loses at most the chunk being built;
:func:`probe_cell.mcap_io.recover.recover` rebuilds a valid file from what a killed writer
left.
"""

from __future__ import annotations

import json
import os
import socket
import time
from collections import Counter
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import IO, Any

from mcap.writer import Writer

from probe_cell.errors import RecordingError
from probe_cell.mcap_io.layout import LIBRARY, ROSBAG2_METADATA, compression_type
from probe_cell.schemas import message_definition, schema_name, starts_with_header

DEFAULT_CHUNK_SIZE = 256 * 1024


def run_metadata(
    *,
    topics: Sequence[str],
    object_name: str = "",
    parameters: Mapping[str, Any] | None = None,
    plan_json: str = "",
    extra: Mapping[str, str] | None = None,
    start_time_ns: int | None = None,
) -> dict[str, str]:
    """The ``probe_cell.run`` metadata record (MCAP metadata values are strings).

    Parameters
    ----------
    topics : sequence of str
        Recorded topics.
    object_name : str
        Object of the run, "" when unknown.
    parameters : mapping, optional
        Planner / run parameters; stored as JSON.
    plan_json : str
        The plan as a ``probe-plan/1`` JSON document, "" when not known at start.
    extra : mapping of str to str, optional
        Further key/value pairs (``--metadata key=value``); they override the above.
    start_time_ns : int, optional
        Start of the recording, ns since the Unix epoch; default now.

    Returns
    -------
    dict of str to str
        Keys ``object``, ``parameters``, ``plan``, ``start_time`` (ISO 8601, UTC),
        ``start_time_ns``, ``host``, ``topics`` (JSON list), plus ``extra``.
    """
    start = time.time_ns() if start_time_ns is None else int(start_time_ns)
    record = {
        "object": object_name,
        "parameters": json.dumps(dict(parameters or {}), sort_keys=True, default=str),
        "plan": plan_json,
        "start_time": datetime.fromtimestamp(start / 1e9, tz=UTC).isoformat(),
        "start_time_ns": str(start),
        "host": socket.gethostname(),
        "topics": json.dumps(list(topics)),
    }
    for key, value in (extra or {}).items():
        record[str(key)] = str(value)
    return record


class CdrMcapWriter:
    """Writes raw CDR messages to an MCAP stream, ``ros2msg`` schemas included.

    A context manager over a binary stream, like :class:`mcap.writer.Writer`: ``__exit__``
    calls :meth:`finish`, which writes the summary and footer (the stream itself stays open;
    the caller owns it).

    Parameters
    ----------
    output : IO[bytes]
        Writable binary stream (a file opened ``"wb"`` or an :class:`io.BytesIO`).
    chunk_size : int
        Uncompressed chunk size [bytes] at which a chunk is closed and written.
    flush_interval_s : float or None
        Close and write the open chunk when it is older than this [s] (checked on every
        :meth:`write` and :meth:`maybe_flush`), so a crash loses at most this much data
        at low message rates. None: size-based only.
    compression : {"auto", "zstd", "lz4", "none"}
        Chunk compression; ``auto`` takes zstd, else lz4, else none.
    search_paths : sequence of Path, optional
        Install prefixes for ``.msg`` lookup (see :func:`probe_cell.schemas.message_definition`).
    clock : callable, optional
        Monotonic clock [s] for the flush interval (tests inject one).
    ros_distro : str, optional
        ``ROS_DISTRO`` of the ``rosbag2`` metadata record; default ``$ROS_DISTRO``, else
        ``jazzy`` (the distribution these files are written for).
    rosbag2_record : bool
        Write that record (False for a copy of a file that has its own).
    """

    def __init__(
        self,
        output: IO[bytes],
        *,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        flush_interval_s: float | None = 1.0,
        compression: str = "auto",
        search_paths: Sequence[Path] | None = None,
        clock=time.monotonic,
        ros_distro: str | None = None,
        rosbag2_record: bool = True,
    ) -> None:
        if chunk_size <= 0:
            raise RecordingError(f"chunk_size must be positive, got {chunk_size!r}")
        if flush_interval_s is not None and not flush_interval_s > 0:
            raise RecordingError(f"flush_interval_s must be positive, got {flush_interval_s!r}")
        self._output = output
        self._writer = Writer(
            output, chunk_size=chunk_size, compression=compression_type(compression)
        )
        self._search_paths = search_paths
        self._flush_interval_s = flush_interval_s
        self._clock = clock
        self._schema_ids: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._types: dict[str, str] = {}
        self._has_header: dict[str, bool] = {}
        self._counts: Counter[str] = Counter()
        self._pending = 0  # messages in the open (unwritten) chunk
        self._chunk_opened_at: float | None = None
        self._finished = False
        self._writer.start(profile="ros2", library=LIBRARY)
        if rosbag2_record:
            distro = ros_distro or os.environ.get("ROS_DISTRO") or "jazzy"
            self._writer.add_metadata(ROSBAG2_METADATA, {"ROS_DISTRO": distro})

    # -- context manager ---------------------------------------------------------------
    def __enter__(self) -> CdrMcapWriter:
        return self

    def __exit__(self, *exc_info) -> None:
        self.finish()

    # -- channels ------------------------------------------------------------------------
    @property
    def topic_types(self) -> dict[str, str]:
        """``{topic: "pkg/msg/Name"}`` of the registered channels."""
        return dict(self._types)

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages written per topic so far."""
        return {topic: self._counts[topic] for topic in self._channels}

    @property
    def finished(self) -> bool:
        return self._finished

    def add_channel(
        self, topic: str, type_name: str, *, metadata: Mapping[str, str] | None = None
    ) -> int:
        """Register ``topic`` with its message type (schema registered once per type).

        Parameters
        ----------
        topic : str
            Topic name, e.g. ``/tip_poses``.
        type_name : str
            ``pkg/msg/Name`` or ``pkg/Name``.
        metadata : mapping, optional
            Channel metadata: rosbag2 stores ``offered_qos_profiles`` (YAML, see
            :mod:`probe_cell.rosbag2_qos`) and ``topic_type_hash`` here. Missing keys are
            written empty (``"[]"``, ``""``), as rosbag2 does for a topic without
            publishers, so every channel carries them.

        Returns
        -------
        int
            The channel id. Registering the same topic again with the same type returns
            the existing id.

        Raises
        ------
        RecordingError
            If the topic is already registered with another type.
        MessageDefinitionError
            If the type's definition cannot be found.
        """
        self._check_open()
        name = schema_name(type_name)
        if topic in self._channels:
            if self._types[topic] != name:
                raise RecordingError(
                    f"topic {topic!r} is already recorded as {self._types[topic]}, not {name}"
                )
            return self._channels[topic]
        self.check_type(name)
        channel_id = self._writer.register_channel(
            topic=topic,
            message_encoding="cdr",
            schema_id=self._schema_ids[name],
            metadata={
                "offered_qos_profiles": "[]",
                "topic_type_hash": "",
                **{str(k): str(v) for k, v in (metadata or {}).items()},
            },
        )
        self._channels[topic] = channel_id
        self._types[topic] = name
        return channel_id

    def check_type(self, type_name: str) -> None:
        """Register the schema of ``type_name`` (once), without a channel.

        Raises
        ------
        MessageDefinitionError
            If the type's definition cannot be found.
        """
        self._check_open()
        name = schema_name(type_name)
        if name not in self._schema_ids:
            text = message_definition(name, self._search_paths)
            self._schema_ids[name] = self._writer.register_schema(
                name=name, encoding="ros2msg", data=text.encode("utf-8")
            )
            self._has_header[name] = starts_with_header(name, self._search_paths)

    def has_channel(self, topic: str) -> bool:
        """True when ``topic`` has a channel (cheap: checked for every message)."""
        return topic in self._channels

    def has_header(self, topic: str) -> bool:
        """True when the messages of ``topic`` start with a ``std_msgs/Header``."""
        return self._has_header[self._types[topic]]

    # -- data ----------------------------------------------------------------------------
    def write(
        self,
        topic: str,
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        sequence: int = 0,
    ) -> None:
        """Append one serialised message.

        Parameters
        ----------
        topic : str
            A topic registered with :meth:`add_channel`.
        data : bytes
            The CDR bytes, written untouched.
        log_time_ns : int
            Receive time [ns since the Unix epoch].
        publish_time_ns : int, optional
            Publish time [ns]; default ``log_time_ns``.
        sequence : int
            Publisher's sequence number (stored modulo 2**32).
        """
        self._check_open()
        channel_id = self._channels.get(topic)
        if channel_id is None:
            raise RecordingError(f"topic {topic!r} has no channel; call add_channel first")
        self._writer.add_message(
            channel_id=channel_id,
            log_time=int(log_time_ns),
            data=bytes(data),
            publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
            sequence=int(sequence) & 0xFFFFFFFF,
        )
        self._counts[topic] += 1
        self._pending += 1
        if self._chunk_opened_at is None:
            self._chunk_opened_at = self._clock()
        self.maybe_flush()

    def maybe_flush(self) -> bool:
        """Write the open chunk if it is older than ``flush_interval_s``; True if written."""
        if (
            self._finished
            or self._flush_interval_s is None
            or self._chunk_opened_at is None
            or self._clock() - self._chunk_opened_at < self._flush_interval_s
        ):
            return False
        self.flush()
        return True

    def flush(self) -> None:
        """Close the open chunk, write it and flush the stream to the OS (no fsync)."""
        self._check_open()
        self._writer.flush()
        self._pending = 0
        self._chunk_opened_at = None

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a metadata record now (outside chunks, so it survives a later crash)."""
        self._check_open()
        self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})
        self._output.flush()

    def add_attachment(
        self, name: str, media_type: str, data: bytes, log_time_ns: int | None = None
    ) -> None:
        """Write an attachment record now (e.g. ``plan/<id>.json``, ``application/json``)."""
        self._check_open()
        now = time.time_ns() if log_time_ns is None else int(log_time_ns)
        self._writer.add_attachment(
            create_time=now, log_time=now, name=name, media_type=media_type, data=bytes(data)
        )
        self._output.flush()

    def finish(self) -> None:
        """Write the last chunk, summary and footer. Idempotent."""
        if self._finished:
            return
        self._writer.finish()
        self._finished = True
        self._output.flush()

    def _check_open(self) -> None:
        if self._finished:
            raise RecordingError("the MCAP writer is finished; no more records can be added")
