"""One exception hierarchy for the cell's drivers (the simulator's too).

Every error a driver raises on purpose is a :class:`DriverError`, below the cell's one root
(:class:`probe_common.errors.ProbeError`). Each subclass carries a
stable machine-readable ``code``; the node turns a :class:`PlanRejectedError` into an
``ExecutionStatus`` with ``STATE_REJECTED`` and the reasons as its message, and never moves.
"""

from __future__ import annotations

from probe_common.errors import ProbeError


class DriverError(ProbeError):
    """Base class of every error the driver raises deliberately."""

    code = "DRIVER_ERROR"


class DriverConfigError(DriverError, ValueError):
    """Invalid driver configuration (driver YAML, probe/stage layout, parameters)."""

    code = "BAD_CONFIG"


class PlanRejectedError(DriverError, ValueError):
    """A plan the driver cannot execute; nothing has moved.

    Parameters
    ----------
    reasons : sequence of str
        Every problem found, each naming the step, probe and bad value.
    """

    code = "REJECTED"

    def __init__(self, reasons):
        self.reasons = tuple(reasons)
        shown = "; ".join(self.reasons[:5])
        more = len(self.reasons) - 5
        if more > 0:
            shown += f"; ... and {more} more"
        super().__init__(shown or "plan rejected")
