"""Reading recordings back: messages (raw or decoded), metadata, channels, attachments.

Pure Python (mcap with the ``mcap_ros2`` decoder), never rclpy.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from probe_cell.errors import RecordingError
from probe_cell.mcap_io.layout import Source, open_source


@dataclass(frozen=True)
class RecordedMessage:
    """One message of a recording, as stored.

    Attributes
    ----------
    topic : str
    schema_name : str
        ``pkg/msg/Name``.
    log_time_ns, publish_time_ns : int
        Receive and publish times [ns since the Unix epoch].
    sequence : int
    data : bytes
        CDR bytes.
    """

    topic: str
    schema_name: str
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: bytes


def iter_raw_messages(
    source: Source, topics: Sequence[str] | None = None
) -> Iterator[RecordedMessage]:
    """Messages of a recording in log-time order, undecoded.

    Parameters
    ----------
    source : path, bytes or IO[bytes]
        A complete (finished or recovered) MCAP file.
    topics : sequence of str, optional
        Only these topics; default all.

    Yields
    ------
    RecordedMessage
    """
    for recorded, _ in _iter_records(source, topics, decode=False):
        yield recorded


def iter_decoded_messages(
    source: Source, topics: Sequence[str] | None = None
) -> Iterator[tuple[RecordedMessage, Any]]:
    """Messages of a recording decoded with the ``mcap_ros2`` decoder (from the schemas).

    Yields
    ------
    (RecordedMessage, object)
        The stored message and its decoded form (attribute access like the ROS message:
        ``msg.header.stamp.sec``, ``msg.poses[0].position.x``).
    """
    yield from _iter_records(source, topics, decode=True)


def _iter_records(
    source: Source, topics: Sequence[str] | None, *, decode: bool
) -> Iterator[tuple[RecordedMessage, Any]]:
    """(stored message, decoded message or None) for both public iterators."""
    stream, close = open_source(source)
    try:
        if decode:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            items = reader.iter_decoded_messages(topics=topics)
        else:
            reader = make_reader(stream)
            items = ((*item, None) for item in reader.iter_messages(topics=topics))
        try:
            for schema, channel, message, decoded in items:
                recorded = RecordedMessage(
                    topic=channel.topic,
                    schema_name=schema.name if schema is not None else "",
                    log_time_ns=message.log_time,
                    publish_time_ns=message.publish_time,
                    sequence=message.sequence,
                    data=message.data,
                )
                yield recorded, decoded
        except (McapError, struct.error, EOFError) as exc:
            raise RecordingError(
                f"recording is unreadable ({type(exc).__name__}: {exc}); if the recorder was "
                "killed, repair it with: probe-mcap-recover BROKEN.mcap FIXED.mcap"
            ) from exc
    finally:
        if close:
            stream.close()


def read_topic_types(source: Source) -> dict[str, str]:
    """``{topic: "pkg/msg/Name"}`` of every channel, from the file's summary (no message is
    read)."""
    stream, close = open_source(source)
    try:
        summary = make_reader(stream).get_summary()
        if summary is None:
            raise RecordingError("the recording has no summary; repair it with probe-mcap-recover")
        return {
            c.topic: summary.schemas[c.schema_id].name if c.schema_id in summary.schemas else ""
            for c in summary.channels.values()
        }
    except (McapError, struct.error, EOFError) as exc:
        raise RecordingError(f"cannot read the summary: {type(exc).__name__}: {exc}") from exc
    finally:
        if close:
            stream.close()


def read_channel_metadata(source: Source) -> dict[str, dict[str, str]]:
    """``{topic: channel metadata}`` of every channel, from the file's summary (rosbag2's
    ``offered_qos_profiles`` and ``topic_type_hash`` live there)."""
    stream, close = open_source(source)
    try:
        summary = make_reader(stream).get_summary()
        if summary is None:
            raise RecordingError("the recording has no summary; repair it with probe-mcap-recover")
        return {c.topic: dict(c.metadata) for c in summary.channels.values()}
    except (McapError, struct.error, EOFError) as exc:
        raise RecordingError(f"cannot read the summary: {type(exc).__name__}: {exc}") from exc
    finally:
        if close:
            stream.close()


def read_metadata(source: Source) -> list[tuple[str, dict[str, str]]]:
    """All metadata records, in file order, as ``(name, {key: value})``."""
    stream, close = open_source(source)
    try:
        return [(m.name, dict(m.metadata)) for m in make_reader(stream).iter_metadata()]
    except (McapError, struct.error, EOFError) as exc:
        raise RecordingError(f"cannot read metadata: {type(exc).__name__}: {exc}") from exc
    finally:
        if close:
            stream.close()


def read_attachments(source: Source) -> list[tuple[str, str, bytes]]:
    """All attachments, in file order, as ``(name, media_type, data)``."""
    stream, close = open_source(source)
    try:
        return [(a.name, a.media_type, a.data) for a in make_reader(stream).iter_attachments()]
    except (McapError, struct.error, EOFError) as exc:
        raise RecordingError(f"cannot read attachments: {type(exc).__name__}: {exc}") from exc
    finally:
        if close:
            stream.close()
