"""Core plans as the driver receives them: the one conversion from the planner's ``Plan``.

A plan reaches a driver as a ``probe_msgs/ManipulationPlan`` on ``/execute``; tools and tests
that plan in-process (the closed loop without DDS, the driver's clearance checks) feed the
driver exactly that: the planner's message conversion
(:func:`probe_planner.conversions.plan_msg_from_plan`) followed by the driver's one reader
(:func:`probe_driver.conversions.driver_plan_from_msg`). It lives in the tooling because it
needs both the planner and the driver interface, which stand side by side.
"""

from __future__ import annotations

from collections.abc import Sequence

from builtin_interfaces.msg import Time

from probe_driver.conversions import driver_plan_from_msg
from probe_driver.plan_records import DriverPlan
from probe_planner.conversions import plan_msg_from_plan
from probe_planner.core.plan import Plan

__all__ = ["driver_plan_from_plan"]


def driver_plan_from_plan(
    plan: Plan,
    plan_id: str,
    *,
    object_radius: float,
    retract_distances: Sequence[float],
    frame_id: str = "world",
) -> DriverPlan:
    """A core :class:`~probe_planner.core.plan.Plan` [µm] → :class:`DriverPlan` [µm], through
    the plan message as on ``/execute``.

    Parameters
    ----------
    plan : Plan
    plan_id : str
    object_radius : float
        The part's radius [µm] (where idle tips are put).
    retract_distances : sequence of float, length 4
        Each probe's retract distance [µm].
    frame_id : str
        World frame name.

    Raises
    ------
    probe_driver.errors.PlanRejectedError
        When the message breaks the driver's size limits.
    """
    msg = plan_msg_from_plan(
        plan,
        frame_id,
        Time(),
        plan_id,
        object_radius=object_radius,
        retract_distances=list(retract_distances),
    )
    return driver_plan_from_msg(msg)
