"""Messages ↔ executive core records, named ``<target>_from_<source>``.

Messages are SI (m, rad); the core is in µm. Leaf conversions (points, quaternions) are the
planner's (:mod:`probe_common.ros.geometry_conversions`); plans are read with the driver's
:func:`probe_driver.conversions.driver_plan_from_msg`, so the executive sees exactly
the plan the driver executes.
"""

from __future__ import annotations

import math

from geometry_msgs.msg import PoseWithCovarianceStamped
from probe_msgs.action import Reorient
from probe_msgs.msg import ExecutionStatus
from probe_msgs.srv import Plan as PlanSrv

from probe_common.ros.geometry_conversions import (
    point_msg_from_point,
    pose_from_msg,
    quat_from_msg,
    quaternion_msg_from_quat,
)
from probe_common.stamps import ns_from_stamp
from probe_executive.core import Feedback, ReorientGoal, ReorientResult, RequestPlan, Status


def goal_from_msg(msg: Reorient.Goal) -> ReorientGoal:
    """Reorient goal → :class:`ReorientGoal` (raises ValueError naming a bad field)."""
    return ReorientGoal(
        object_name=msg.object_name,
        start_orientation=quat_from_msg(msg.start_orientation),
        goal_orientation=quat_from_msg(msg.goal_orientation),
        tolerance=float(msg.tolerance),
        max_replans=int(msg.max_replans),
    )


def status_from_msg(msg: ExecutionStatus) -> Status:
    """probe_msgs/ExecutionStatus → :class:`Status`."""
    return Status(
        int(msg.state),
        msg.plan_id,
        int(msg.step_index),
        int(msg.step_count),
        float(msg.step_progress),
        float(msg.progress),
        msg.message,
        ns_from_stamp(msg.header.stamp),
    )


def measurement_from_msg(msg: PoseWithCovarianceStamped) -> tuple[int, tuple, tuple]:
    """PoseWithCovarianceStamped [m] → (stamp [ns], position [µm], orientation x,y,z,w)."""
    position, orientation = pose_from_msg(msg.pose.pose)
    return ns_from_stamp(msg.header.stamp), position, orientation


def plan_request_from_command(cmd: RequestPlan) -> PlanSrv.Request:
    """:class:`RequestPlan` → a /plan request (no execute: the executive sends the plan)."""
    req = PlanSrv.Request()
    req.object_name = cmd.object_name
    req.start_orientation = quaternion_msg_from_quat(cmd.start_orientation)
    req.goal_orientation = quaternion_msg_from_quat(cmd.goal_orientation)
    req.start_position = point_msg_from_point(cmd.start_position)
    # The goal keeps the part where it is: a reorientation, no translation.
    req.goal_position = point_msg_from_point(cmd.start_position)
    req.start_grasp = [] if cmd.start_grasp is None else [int(c) for c in cmd.start_grasp]
    req.regrasp = bool(cmd.regrasp)
    # The goal as given: the executive measures its error against that orientation.
    req.goal_symmetry = "none"
    req.execute = False
    return req


def feedback_msg_from_feedback(fb: Feedback) -> Reorient.Feedback:
    """:class:`Feedback` → Reorient feedback (``current_error`` [rad], NaN sent as 0)."""
    return Reorient.Feedback(
        step_index=int(fb.step_index),
        step_count=int(fb.step_count),
        progress=float(fb.progress),
        replans=int(fb.replans),
        current_error=0.0 if math.isnan(fb.current_error) else float(fb.current_error),
        message=fb.message,
    )


def result_msg_from_result(result: ReorientResult) -> Reorient.Result:
    """:class:`ReorientResult` → Reorient result (``final_error`` [rad]; NaN: -1, none measured)."""
    return Reorient.Result(
        success=result.outcome.value == "succeeded",
        final_error=-1.0 if math.isnan(result.final_error) else float(result.final_error),
        replans=int(result.replans),
        reason=result.reason,
    )


__all__ = [
    "feedback_msg_from_feedback",
    "goal_from_msg",
    "measurement_from_msg",
    "plan_request_from_command",
    "result_msg_from_result",
    "status_from_msg",
]
