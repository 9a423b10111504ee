"""The one root of the cell's deliberate errors and the kinds every package shares (no ROS).

Every error a package of the cell raises on purpose is a :class:`ProbeError`; each package
hangs its own hierarchy below it:

- the planning contract: :class:`PlannerError` (here, because the shared records raise two
  of its kinds) with :class:`InvalidRequestError` and :class:`ConfigError`;
  :mod:`probe_planner.core.errors` adds ``NoPathError``, ``MeshError``, ...;
- the driver: ``probe_driver.errors.DriverError`` (``DriverConfigError``,
  ``PlanRejectedError``);
- the recording tools: ``probe_cell.errors.RecordingError``;
- the executive: ``probe_executive.errors.ExecutiveError``.

The shared records (the probe layout, quaternions, cones) validate at the boundary and
raise :class:`InvalidRequestError` or :class:`ConfigError`, so a bad layout or a bad
quaternion is the same exception whichever package reads it (the driver wraps it in its
``DriverConfigError``). Every class carries a stable machine-readable ``code`` (for the
planner's kinds, the ``error_code`` string of ``probe_msgs/srv/Plan``); a service turns its
package's errors into ``success=false`` plus that code and the message.
"""

from __future__ import annotations

__all__ = ["ConfigError", "InvalidRequestError", "PlannerError", "ProbeError"]


class ProbeError(Exception):
    """Root of every error a package of the cell raises deliberately."""

    code = "PROBE_ERROR"


class PlannerError(ProbeError):
    """Base class of every error the planning core and the shared records raise deliberately."""

    code = "PLANNER_ERROR"


class InvalidRequestError(PlannerError, ValueError):
    """A request or argument is malformed (NaN, wrong shape, non-unit quaternion...)."""

    code = "INVALID_REQUEST"


class ConfigError(PlannerError, ValueError):
    """Invalid configuration (probe layout YAML, planner parameters)."""

    code = "BAD_CONFIG"
