"""Execution states and phases of the driver (no ROS): values and names in one place.

The values equal ``probe_msgs/msg/ExecutionStatus.STATE_*`` and ``PHASE_*``
(``tests/ros/test_conversions.py`` checks them against the built message); the names are
what the cell prints, records and shows (``"succeeded"``, ``"cancelled"``...).
"""

from __future__ import annotations

import enum

__all__ = [
    "EXECUTION_STATE_NAMES",
    "PART_LOST",
    "ExecutionPhase",
    "ExecutionState",
    "execution_state_name",
]

#: How a FAILED status says the part was dropped (``probe 3 slipped at step 4, part lost``):
#: the driver holds nothing, the part lies where it fell (docs/driver.md).
PART_LOST = "part lost"


class ExecutionState(enum.IntEnum):
    """Execution state (values equal ``probe_msgs/msg/ExecutionStatus.STATE_*``)."""

    IDLE = 0
    EXECUTING = 1
    SUCCEEDED = 2
    CANCELLED = 3
    REJECTED = 4
    FAILED = 5

    @property
    def label(self) -> str:
        """The state's name as people read it (``"succeeded"``)."""
        return self.name.lower()


class ExecutionPhase(enum.IntEnum):
    """What the probes are doing (values equal ``ExecutionStatus.PHASE_*``)."""

    NONE = 0
    APPROACH = 1
    STEP = 2


#: ``ExecutionStatus.state`` names, by value (STATE_IDLE = 0 ... STATE_FAILED = 5).
EXECUTION_STATE_NAMES = tuple(state.label for state in ExecutionState)


def execution_state_name(state: int, unknown: str = "") -> str:
    """The name of an ``ExecutionStatus.state`` value, or ``unknown`` for another value."""
    return EXECUTION_STATE_NAMES[state] if 0 <= state < len(EXECUTION_STATE_NAMES) else unknown
