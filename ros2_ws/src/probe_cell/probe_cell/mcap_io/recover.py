"""Recovering a recording a killed writer left: :func:`recover` and ``probe-mcap-recover``.

The writer flushes every chunk as it closes (:mod:`probe_cell.mcap_io.writer`), so a crash
loses at most the chunk being built; :func:`recover` rewrites every complete record into a
valid file. ``probe-mcap-recover BROKEN.mcap FIXED.mcap`` is the one command for it.
"""

from __future__ import annotations

import argparse
import io
import struct
import sys
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    Footer,
    Message,
    Metadata,
    Schema,
)
from mcap.stream_reader import breakup_chunk
from mcap.writer import Writer

from probe_cell.errors import RecordingError
from probe_cell.mcap_io.layout import LIBRARY, MCAP_MAGIC, Source, compression_type, open_source


@dataclass(frozen=True)
class RecoveryReport:
    """What :func:`recover` found and rewrote.

    Attributes
    ----------
    messages : int
        Messages rewritten.
    chunks : int
        Complete, valid chunks read.
    bad_chunks : int
        Complete chunks skipped because their CRC or compression was corrupt.
    metadata, attachments : int
        Records rewritten.
    complete : bool
        True when the input had its footer (it was not truncated).
    truncated_at : int or None
        Offset [bytes] of the first incomplete record, None when complete.
    topics : dict of str to int
        Messages per topic.
    """

    messages: int
    chunks: int
    bad_chunks: int
    metadata: int
    attachments: int
    complete: bool
    truncated_at: int | None
    topics: dict[str, int] = field(default_factory=dict)


def _parse_record(opcode: int, body: bytes):
    """Parse one record body with mcap's record classes; None for records we do not keep."""
    stream = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.SCHEMA:
        return Schema.read(stream)
    if opcode == Opcode.CHANNEL:
        return Channel.read(stream)
    if opcode == Opcode.MESSAGE:
        return Message.read(stream, len(body))
    if opcode == Opcode.CHUNK:
        return Chunk.read(stream)
    if opcode == Opcode.METADATA:
        return Metadata.read(stream)
    if opcode == Opcode.ATTACHMENT:
        return Attachment.read(stream)
    if opcode == Opcode.FOOTER:
        return Footer.read(stream)
    return None  # header, indexes, statistics, summary offsets, data end: rebuilt by Writer


def recover(source: Source, output: IO[bytes], *, compression: str = "auto") -> RecoveryReport:
    """Rewrite every complete record of a (possibly truncated) MCAP file into a valid one.

    Reads the input record by record with its own framing (opcode, length, body), so a
    record cut short by a crash ends the scan instead of being half-parsed. Chunks are
    checked against their CRC and decompressed; a corrupt chunk is skipped and the scan
    goes on. Schemas, channels, messages (original times and sequence numbers), metadata
    and attachments are written to ``output`` through :class:`mcap.writer.Writer`, which
    adds fresh indexes, statistics, summary and footer.

    Parameters
    ----------
    source : path, bytes or IO[bytes]
        The broken (or intact) recording.
    output : IO[bytes]
        Writable stream for the repaired file (left open).
    compression : {"auto", "zstd", "lz4", "none"}

    Returns
    -------
    RecoveryReport

    Raises
    ------
    RecordingError
        If ``source`` does not start with the MCAP magic.
    """
    stream, close = open_source(source)
    try:
        return _recover(stream, output, compression)
    finally:
        if close:
            stream.close()


def _recover(stream: IO[bytes], output: IO[bytes], compression: str) -> RecoveryReport:
    magic = stream.read(len(MCAP_MAGIC))
    if magic != MCAP_MAGIC:
        raise RecordingError(f"not an MCAP file: starts with {magic!r}, not {MCAP_MAGIC!r}")
    writer = Writer(output, compression=compression_type(compression))
    writer.start(profile="ros2", library=f"{LIBRARY} (recovered)")
    schema_map: dict[int, int] = {}
    channel_map: dict[int, int] = {}
    channel_topic: dict[int, str] = {}
    pending_channels: dict[int, Channel] = {}
    topics: Counter[str] = Counter()
    counts = Counter()
    complete = False
    offset = len(MCAP_MAGIC)

    def on_schema(schema: Schema) -> None:
        if schema.id not in schema_map and schema.id != 0:
            schema_map[schema.id] = writer.register_schema(
                schema.name, schema.encoding, schema.data
            )

    def on_channel(channel: Channel) -> None:
        if channel.id in channel_map:
            return
        if channel.schema_id != 0 and channel.schema_id not in schema_map:
            pending_channels[channel.id] = channel  # its schema comes later
            return
        channel_map[channel.id] = writer.register_channel(
            channel.topic,
            channel.message_encoding,
            schema_map.get(channel.schema_id, 0),
            dict(channel.metadata),
        )
        channel_topic[channel.id] = channel.topic

    def on_message(message: Message) -> None:
        if message.channel_id not in channel_map and message.channel_id in pending_channels:
            on_channel(pending_channels[message.channel_id])
        if message.channel_id not in channel_map:
            counts["orphans"] += 1
            return
        writer.add_message(
            channel_id=channel_map[message.channel_id],
            log_time=message.log_time,
            data=message.data,
            publish_time=message.publish_time,
            sequence=message.sequence,
        )
        counts["messages"] += 1
        topics[channel_topic[message.channel_id]] += 1

    while True:
        head = stream.read(9)
        if len(head) < 9:
            break
        opcode, length = struct.unpack("<BQ", head)
        body = stream.read(length)
        if len(body) < length:
            break
        offset += 9 + length
        try:
            record = _parse_record(opcode, body)
        except (McapError, struct.error, UnicodeDecodeError, ValueError):
            counts["bad_records"] += 1
            continue
        if isinstance(record, Chunk):
            try:
                inner = breakup_chunk(record, validate_crc=True)
            except Exception:  # any codec or CRC failure means a corrupt chunk
                counts["bad_chunks"] += 1
                continue
            counts["chunks"] += 1
            for item in inner:
                if isinstance(item, Schema):
                    on_schema(item)
                elif isinstance(item, Channel):
                    on_channel(item)
                elif isinstance(item, Message):
                    on_message(item)
        elif isinstance(record, Schema):
            on_schema(record)
        elif isinstance(record, Channel):
            on_channel(record)
        elif isinstance(record, Message):
            on_message(record)
        elif isinstance(record, Metadata):
            writer.add_metadata(record.name, dict(record.metadata))
            counts["metadata"] += 1
        elif isinstance(record, Attachment):
            writer.add_attachment(
                record.create_time, record.log_time, record.name, record.media_type, record.data
            )
            counts["attachments"] += 1
        elif isinstance(record, Footer):
            complete = True
            break
    writer.finish()
    output.flush()
    return RecoveryReport(
        messages=counts["messages"],
        chunks=counts["chunks"],
        bad_chunks=counts["bad_chunks"],
        metadata=counts["metadata"],
        attachments=counts["attachments"],
        complete=complete,
        truncated_at=None if complete else offset,
        topics=dict(topics),
    )


def main(argv: Sequence[str] | None = None) -> int:
    """``probe-mcap-recover BROKEN.mcap FIXED.mcap``: the one command that repairs a recording."""
    parser = argparse.ArgumentParser(
        prog="probe-mcap-recover",
        description=(
            "Rewrite every complete record of a truncated MCAP file (e.g. left by a killed "
            "recorder) into a valid file. Only the chunk being written at the crash is lost."
        ),
    )
    parser.add_argument("broken", help="damaged or truncated MCAP file")
    parser.add_argument("fixed", help="repaired MCAP file to write (must differ from broken)")
    parser.add_argument("--compression", default="auto", choices=["auto", "zstd", "lz4", "none"])
    args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    if Path(args.broken).resolve() == Path(args.fixed).resolve():
        parser.error("FIXED must be a different file from BROKEN")
    try:
        with open(args.fixed, "wb") as out:
            report = recover(args.broken, out, compression=args.compression)
    except RecordingError as exc:
        Path(args.fixed).unlink(missing_ok=True)
        print(f"probe-mcap-recover: {exc}", file=sys.stderr)
        return 2
    state = "complete" if report.complete else f"truncated at byte {report.truncated_at}"
    print(
        f"probe-mcap-recover: input {state}; recovered {report.messages} messages in "
        f"{report.chunks} chunks ({report.bad_chunks} corrupt chunks skipped), "
        f"{report.metadata} metadata, {report.attachments} attachments -> {args.fixed}",
        flush=True,
    )
    for topic, count in sorted(report.topics.items()):
        print(f"  {topic}: {count}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
