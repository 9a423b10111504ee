"""Exceptions of the executive, below the cell's one root (``probe_common.errors.ProbeError``)."""

from __future__ import annotations

from probe_common.errors import ProbeError


class ExecutiveError(ProbeError):
    """Base of the executive's errors."""

    code = "EXECUTIVE_ERROR"


class ExecutiveConfigError(ExecutiveError, ValueError):
    """A bad executive parameter (the message names it)."""

    code = "BAD_CONFIG"
