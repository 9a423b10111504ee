"""One exception hierarchy for the planning core.

Every error the core raises on purpose is a :class:`PlannerError`, below the cell's one
root (:class:`probe_common.errors.ProbeError`). ``PlannerError`` and the two kinds the
shared records raise too (:class:`InvalidRequestError`, :class:`ConfigError`) are defined
in :mod:`probe_common.errors` and imported here, so the core's API names them. Each
subclass carries a stable machine-readable ``code`` (the ``error_code`` string of
``probe_msgs/srv/Plan``); the service turns any ``PlannerError`` into
``success=false`` plus that code and the message, and nothing else crosses the boundary.
"""

from __future__ import annotations

from probe_common.errors import ConfigError, InvalidRequestError, PlannerError

__all__ = [
    "CacheError",
    "ConfigError",
    "IneligibleGraspError",
    "InvalidRequestError",
    "MeshError",
    "NoPathError",
    "PlannerError",
    "PlanningTimeoutError",
    "UnknownObjectError",
]


class UnknownObjectError(InvalidRequestError):
    """An object name or path that is not among the configured objects."""

    code = "UNKNOWN_OBJECT"


class MeshError(InvalidRequestError):
    """A part that cannot be used: its file is empty, not a mesh, degenerate, too large,
    of several bodies or of an implausible size, or the part offers no usable contacts."""

    code = "BAD_MESH"


class IneligibleGraspError(InvalidRequestError):
    """A given start grasp is not eligible (inaccessible, colliding or unstable)."""

    code = "INELIGIBLE_GRASP"


class NoPathError(PlannerError):
    """No plan joins the start to the goal on the searched graph.

    Attributes
    ----------
    diagnosis : NoPathDiagnosis or None
        Why, with the counts and the closest reachable orientation
        (:mod:`probe_planner.core.diagnosis`); set by ``Planner.plan``, None when the error
        comes from a lower layer (a bare search).
    """

    code = "NO_PATH"

    # ``diagnosis`` is typed ``object``: the diagnosis module sits above this one (it
    # imports the eligibility tests, which raise these errors), so naming its class here
    # would make a cycle, even for type checkers.
    def __init__(self, message: str = "", diagnosis: object | None = None) -> None:
        super().__init__(message)
        self.diagnosis = diagnosis


class PlanningTimeoutError(PlannerError):
    """The search exceeded its time limit."""

    code = "TIMEOUT"


class CacheError(PlannerError):
    """A graph cache file that is unreadable or does not match its key."""

    code = "CACHE_ERROR"
