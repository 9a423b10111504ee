"""``probe-plan --trajectory FILE``: the plan's motion as a joint trajectory (JSON).

The plan goes the way a driver receives it (the plan message of ``/execute``, read back by
:func:`probe_driver.conversions.driver_plan_from_msg`), is checked and turned into motion
from the stages' default home exactly as the driver does
(:func:`probe_driver.joint_trajectory.joint_points_from_home`), and written as a
``probe-joint-trajectory/1`` document: the twelve stage axes' points (``positions`` [m],
``velocities`` [m/s], ``time_from_start`` [s]) and the gait and contact markers
(docs/driver.md, "Joint trajectories"). The message bindings are imported only here, so
``probe-plan`` without ``--trajectory`` needs no ROS.
"""

from __future__ import annotations

from probe_planner.core.plan import Plan
from probe_planner.core.planner import Planner

__all__ = ["TRAJECTORY_PERIOD", "trajectory_document"]

#: Largest time between two points [s] (the driver's default control period).
TRAJECTORY_PERIOD = 0.01


def trajectory_document(planner: Planner, plan: Plan, plan_id: str = "probe-plan") -> dict:
    """The ``probe-joint-trajectory/1`` document of ``plan`` (JSON types).

    Raises
    ------
    PlanRejectedError
        When the driver would refuse the plan from its home (with the reasons).
    """
    from builtin_interfaces.msg import Time

    from probe_driver.conversions import driver_plan_from_msg, trajectory_document_from_points
    from probe_driver.joint_trajectory import joint_points_from_home
    from probe_driver.stages import default_home_tips
    from probe_planner.conversions import plan_msg_from_plan

    msg = plan_msg_from_plan(
        plan,
        "world",
        Time(),
        plan_id,
        object_radius=planner.obj.radius,
        retract_distances=[p.retract_distance for p in planner.probes],
    )
    stages = tuple(planner.probes)
    points = joint_points_from_home(
        driver_plan_from_msg(msg), stages, default_home_tips(stages), TRAJECTORY_PERIOD
    )
    return trajectory_document_from_points(points)
