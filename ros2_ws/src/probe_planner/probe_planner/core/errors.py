"""One exception hierarchy for the planning core.

Every error the core raises on purpose is a :class:`PlannerError`. Each subclass carries a
stable machine-readable ``code`` (the ``error_code`` string of ``probe_msgs/srv/Plan``);
the service turns any ``PlannerError`` into ``success=false`` plus that code and the
message, and nothing else crosses the boundary.
"""

from __future__ import annotations


class PlannerError(Exception):
    """Base class of every error the planning core raises deliberately."""

    code = "PLANNER_ERROR"


class InvalidRequestError(PlannerError, ValueError):
    """A request or argument is malformed (NaN, wrong shape, non-unit quaternion...)."""

    code = "INVALID_REQUEST"


class UnknownObjectError(InvalidRequestError):
    """An object name or path that is not among the configured objects."""

    code = "UNKNOWN_OBJECT"


class MeshError(InvalidRequestError):
    """A mesh file that cannot be used: empty, not a mesh, degenerate, too large."""

    code = "BAD_MESH"


class ConfigError(PlannerError, ValueError):
    """Invalid configuration (probe layout YAML, planner parameters)."""

    code = "BAD_CONFIG"


class IneligibleGraspError(InvalidRequestError):
    """A given start grasp is not eligible (inaccessible, colliding or unstable)."""

    code = "INELIGIBLE_GRASP"


class NoPathError(PlannerError):
    """No plan joins the start to the goal on the searched graph."""

    code = "NO_PATH"


class PlanningTimeoutError(PlannerError):
    """The search exceeded its time limit."""

    code = "TIMEOUT"


class CacheError(PlannerError):
    """A graph cache file that is unreadable or does not match its key."""

    code = "CACHE_ERROR"
