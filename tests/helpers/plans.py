"""Plans for the closed-loop tests: the cam's demo goal, core plans as the driver sees them."""

from __future__ import annotations

from typing import Any

from helpers.imports import require_module

#: 120° about a tilted axis (the demo's reorientation; needs finger gaits).
CAM_GOAL = (0.0, 0.5196152, 0.6928203, 0.5)


def driver_plan_of(planner: Any, plan: Any, plan_id: str = "p") -> Any:
    """A core plan as the driver receives it (through the plan message, as on /execute)."""
    require_module("probe_msgs.msg")
    from probe_tools.driver_plans import driver_plan_from_plan

    return driver_plan_from_plan(
        plan,
        plan_id,
        object_radius=planner.obj.radius,
        retract_distances=[p.retract_distance for p in planner.probes],
    )
