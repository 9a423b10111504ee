"""Errors of the recording tools, below the cell's one root (``probe_common.errors.ProbeError``)."""

from __future__ import annotations

from probe_common.errors import ProbeError


class RecordingError(ProbeError):
    """A recording that cannot be written, read, recovered or replayed."""

    code = "RECORDING_ERROR"


class MessageDefinitionError(RecordingError, ValueError):
    """A ROS message type whose ``.msg`` definition (or a nested one) cannot be found or read."""

    code = "MISSING_DEFINITION"
