"""The executive's health for ``/diagnostics`` (no ROS; docs/executive.md, "Health").

One status, ``<node>: executive``: the phase (``idle`` between goals), the replans of the
current (or last) goal, goals run, and the age of the newest measured pose (wall time
since it arrived). Levels: while a goal runs, WARN when the measurement is older than
:data:`MEASUREMENT_AGE_S` ``[0]`` and ERROR above ``[1]`` (the loop is blind: a deviation
would go unseen); WARN when the last goal failed; else OK.
"""

from __future__ import annotations

import math

from probe_common.health import HealthStatus, Level, level_from_thresholds

__all__ = ["MEASUREMENT_AGE_S", "executive_health"]

#: Measurement age thresholds (WARN, ERROR) while a goal runs [s, wall clock].
MEASUREMENT_AGE_S = (0.5, 2.0)


def executive_health(
    name: str,
    hardware_id: str,
    *,
    phase: str,
    replans: int,
    goals: int,
    measurement_age: float,
    last_outcome: str,
) -> HealthStatus:
    """The executive's status.

    Parameters
    ----------
    phase : str
        The core's phase (``"executing"``...), or ``"idle"`` when no goal runs.
    measurement_age : float
        Wall time since the last measured pose [s] (``inf`` before the first).
    last_outcome : str
        ``"succeeded"``, ``"failed: reason"``..., or ``""`` before the first goal.
    """
    values = {
        "phase": phase,
        "replans": replans,
        "goals": goals,
        "measurement_age_s": measurement_age,
        "last_outcome": last_outcome,
    }
    if phase != "idle":
        warn, error = MEASUREMENT_AGE_S
        level = level_from_thresholds(measurement_age, warn, error)
        if level != Level.OK:
            age = (
                "no measurement yet"
                if math.isinf(measurement_age)
                else (f"measurement {measurement_age:.1f} s old")
            )
            return HealthStatus.of(name, hardware_id, level, f"{phase}: {age}", values)
        return HealthStatus.of(name, hardware_id, Level.OK, f"{phase}, {replans} replan(s)", values)
    if last_outcome.startswith("failed"):
        return HealthStatus.of(
            name, hardware_id, Level.WARN, f"idle; last goal {last_outcome}", values
        )
    return HealthStatus.of(name, hardware_id, Level.OK, "idle", values)
