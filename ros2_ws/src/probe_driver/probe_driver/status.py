"""What every executor of a plan reports on ``execution_status`` (no ROS).

The simulator (:mod:`probe_driver_sim.driver`) and ``probe-trajectory-bridge``
(:mod:`probe_driver.bridge`) report the same statuses: :class:`DriverStatus` (the fields of
``probe_msgs/msg/ExecutionStatus``), :func:`running_status` (the step, the approach or a
re-seat, and the progress, from the nominal trajectory) and :func:`step_label` (how people
read a step). The message conversion is
:func:`probe_driver.conversions.status_msg_from_status`.
"""

from __future__ import annotations

from dataclasses import dataclass

from probe_common.execution import ExecutionPhase, ExecutionState
from probe_driver.plan_records import DriverPlan
from probe_driver.trajectory import Trajectory

__all__ = ["DriverStatus", "rejected_status", "running_status", "step_label"]


@dataclass(frozen=True)
class DriverStatus:
    """What ``/execution_status`` reports (see ExecutionStatus.msg).

    ``step_index`` is 0-based (an index into the plan's steps, -1 before the first step);
    every text a person reads numbers steps from 1 (:func:`step_label`).
    """

    state: ExecutionState
    plan_id: str = ""
    step_index: int = -1
    step_count: int = 0
    step_progress: float = 0.0
    progress: float = 0.0
    message: str = ""
    phase: ExecutionPhase = ExecutionPhase.NONE


def step_label(step_index: int, step_count: int, kind: str = "") -> str:
    """How people read a step: ``"step 3 of 10 (gait)"`` for index 2 (1-based), or
    ``"the approach"`` for index -1."""
    if step_index < 0:
        return "the approach"
    return f"step {step_index + 1} of {step_count}" + (f" ({kind})" if kind else "")


def running_status(plan: DriverPlan, trajectory: Trajectory, tau: float) -> DriverStatus:
    """The ``EXECUTING`` status of ``plan`` at trajectory time ``tau`` [s]: the step (or
    the approach, or a re-seat) and the progress, as every executor of a plan reports it."""
    progress = trajectory.progress_at(tau)
    i, n = progress.step_index, trajectory.step_count
    approach = i < 0
    reseat = approach and progress.phase == "reseat"
    return DriverStatus(
        ExecutionState.EXECUTING,
        trajectory.plan_id,
        i,
        n,
        progress.step_progress,
        progress.progress,
        "re-seating the grasp on the plan's start"
        if reseat
        else "approaching the start grasp"
        if approach
        else step_label(i, n, plan.steps[i].kind.name.lower()),
        ExecutionPhase.APPROACH if approach else ExecutionPhase.STEP,
    )


def rejected_status(plan_id: str, step_count: int, reason: str) -> DriverStatus:
    """The ``REJECTED`` status of a refused plan: ``plan 'x' rejected: <reason>``."""
    return DriverStatus(
        ExecutionState.REJECTED,
        plan_id,
        step_count=step_count,
        message=f"plan {plan_id!r} rejected: {reason}",
    )
