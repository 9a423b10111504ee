"""Errors of the recording tools, in the project's one hierarchy (:class:`PlannerError`)."""

from __future__ import annotations

from probe_planner.core.errors import ConfigError, PlannerError


class RecordingError(PlannerError):
    """A recording that cannot be written, read, recovered or replayed."""

    code = "RECORDING_ERROR"


class MessageDefinitionError(ConfigError):
    """A ROS message type whose ``.msg`` definition (or a nested one) cannot be found or read."""

    code = "MISSING_DEFINITION"
