"""The recordings' file layout, shared by the writer, the readers and the recovery.

Files follow rosbag2's MCAP layout (profile ``ros2``, schema encoding ``ros2msg``, schema
name ``pkg/msg/Name``, message encoding ``cdr``, channel metadata ``offered_qos_profiles``
and ``topic_type_hash``, a ``rosbag2`` metadata record with ``ROS_DISTRO``), so the mcap
reader with the ``mcap_ros2`` decoder, ``ros2 bag`` (MCAP storage plugin), rosbags and
Foxglove open them. Pure Python: mcap only, never rclpy.
"""

from __future__ import annotations

import io
import os
from typing import IO

from mcap.writer import CompressionType

from probe_cell.errors import RecordingError

MCAP_MAGIC = b"\x89MCAP0\r\n"


RUN_METADATA = "probe_cell.run"


PLAN_METADATA = "probe_cell.plan"


STOP_METADATA = "probe_cell.stop"


#: rosbag2's own metadata record (its MCAP storage reads ``ROS_DISTRO`` from it).
ROSBAG2_METADATA = "rosbag2"


LIBRARY = "probe_cell/0.1.0"


Source = str | os.PathLike | IO[bytes] | bytes


def compression_type(name: str) -> CompressionType:
    """Resolve ``auto`` / ``zstd`` / ``lz4`` / ``none`` against the installed codecs."""
    available = {"none": CompressionType.NONE}
    try:
        import lz4.frame  # noqa: F401

        available["lz4"] = CompressionType.LZ4
    except ImportError:
        pass
    try:
        import zstandard  # noqa: F401

        available["zstd"] = CompressionType.ZSTD
    except ImportError:
        pass
    if name == "auto":
        for preferred in ("zstd", "lz4", "none"):
            if preferred in available:
                return available[preferred]
    if name not in available:
        raise RecordingError(
            f"compression {name!r} is not available; choose one of {sorted(available)} or 'auto'"
        )
    return available[name]


def open_source(source: Source):
    """Open ``source`` and return ``(stream, close)``."""
    if isinstance(source, bytes | bytearray | memoryview):
        return io.BytesIO(bytes(source)), False
    if isinstance(source, str | os.PathLike):
        try:
            return open(source, "rb"), True  # the caller closes it
        except OSError as exc:
            raise RecordingError(f"cannot open recording {str(source)!r}: {exc}") from exc
    source.seek(0)
    return source, False
